"""What every structure offers the coupling: its ports, its outputs, its receptance.

:class:`Structure` is the common base of the four kinds of structure a base can stand
on (the structure file's ``[structure] kind``):

- :class:`~hexlin.structure.rigid_structure.RigidStructure` (``rigid``): one body, optionally on a
  six-spring mount;
- :class:`~hexlin.structure.matrix_structure.MatrixStructure` (``matrices``): mass, damping and
  stiffness matrices, dense or ``scipy.sparse``;
- :class:`~hexlin.structure.modal_structure.ModalStructure` (``modal``): normal modes, optionally
  with the truncated modes' residual flexibility;
- :class:`~hexlin.structure.frf.FRFStructure` (``frf``): receptance FRFs on a grid.

Each gives the same interface: ``kind`` and ``name``, ``n`` (its DOFs), ``per_joint``
and :meth:`~Structure.joint_widths` (one interface at G, or one port a base joint), the
maps from its DOFs to the ports (:meth:`~Structure.interface_map`,
:meth:`~Structure.joint_map`) and to its outputs (:meth:`~Structure.output_map`,
:meth:`~Structure.output_names`), ``rigid_body_modes`` and ``free``,
:meth:`~Structure.port_receptance` (the dynamic data at its ports and outputs) and
:meth:`~Structure.to_dict`. ``Structure(M=..., C=..., K=..., kind=...)`` still builds
the subclass of that kind.
"""

from __future__ import annotations

import abc

import numpy as np

from ..errors import ModelError, shown


class Structure(abc.ABC):
    """A linear structure the isolator's base stands on (the common base of every kind).

    ``Structure(M=..., C=..., K=..., kind=...)`` builds the subclass of that ``kind``
    (``matrices`` by default), with the arguments of
    :class:`~hexlin.structure.matrix_structure.MatrixStructure`; the constructors
    :func:`~hexlin.structure.rigid_structure.rigid`,
    :func:`~hexlin.structure.matrix_structure.matrices`,
    :func:`~hexlin.structure.modal_structure.modal` and :func:`~hexlin.structure.frf.frf`
    validate their inputs as data first.

    Attributes
    ----------
    kind : str
        ``rigid``, ``matrices``, ``modal`` or ``frf``.
    name : str
        A label.
    """

    #: The kinds, in the order the structure file's ``[structure] kind`` lists them.
    KIND_NAMES = ("rigid", "matrices", "modal", "frf")
    #: The subclass of each kind (filled as they are defined).
    KINDS: dict = {}
    #: The kind a subclass implements (None: the base).
    KIND: str | None = None

    def __init_subclass__(cls, **options):
        super().__init_subclass__(**options)
        if cls.KIND is not None:
            Structure.KINDS.setdefault(cls.KIND, cls)

    def __new__(cls, *args, **kwargs):
        if cls is Structure:
            kind = kwargs.get("kind", args[3] if len(args) > 3 else "matrices")
            if kind not in Structure.KINDS:
                raise ModelError(f"structure.kind: must be one of "
                                 f"{', '.join(Structure.KIND_NAMES)}, got {shown(kind)}")
            cls = Structure.KINDS[kind]
        return super().__new__(cls)

    @property
    @abc.abstractmethod
    def n(self) -> int:
        """Number of DOFs."""

    @property
    @abc.abstractmethod
    def per_joint(self) -> bool:
        """Whether each base joint has its own interface DOFs."""

    @abc.abstractmethod
    def joint_widths(self) -> tuple:
        """Interface DOFs of each base joint (3 or 6), for a per-joint interface.

        Returns
        -------
        tuple of int
        """

    @abc.abstractmethod
    def interface_map(self, reference_point) -> np.ndarray:
        """``Tz`` with base motion at G ``z = Tz x`` (its transpose loads the structure).

        Parameters
        ----------
        reference_point : array_like, shape (3,)
            G, the isolator's base point (space frame, m).

        Returns
        -------
        ndarray, shape (6, n)
        """

    @abc.abstractmethod
    def joint_map(self) -> np.ndarray:
        """``Tv`` with the stacked joint motions ``v = Tv x`` (6 rows a joint; the rotation
        rows of a three-DOF joint are zero).

        Returns
        -------
        ndarray, shape (6 n_joints, n)
        """

    def output_names(self) -> tuple:
        """Names of the ``structure_motion`` signals, in order.

        Returns
        -------
        tuple of str
        """
        return tuple(f"structure_{k}" for k in self.output_dofs)

    def output_map(self) -> np.ndarray:
        """Rows picking the ``structure_motion`` signals from ``x``.

        Returns
        -------
        ndarray, shape (n_out, n)
        """
        S = np.zeros((len(self.output_dofs), self.n))
        S[np.arange(len(self.output_dofs)), self._output_columns()] = 1.0
        return S

    def _output_columns(self):
        """The columns of ``x`` of the ``structure_motion`` signals (their DOFs)."""
        return list(self.output_dofs.values())

    @property
    @abc.abstractmethod
    def rigid_body_modes(self) -> int:
        """Number of rigid-body motions (K singular)."""

    @property
    def free(self) -> bool:
        """Whether the structure has rigid-body motions."""
        return self.rigid_body_modes > 0

    def port_map(self, reference_point=None) -> np.ndarray:
        """The rows of the ports, then the outputs: ``joint_map()`` (per-joint) or
        ``interface_map(reference_point)``, stacked over ``output_map()``.

        Parameters
        ----------
        reference_point : array_like, shape (3,), optional
            G (space frame, m), for an interface at G; default the origin.

        Returns
        -------
        ndarray, shape (n_ports + n_out, n)
        """
        G = np.zeros(3) if reference_point is None else reference_point
        ports = self.joint_map() if self.per_joint else self.interface_map(G)
        return np.vstack([ports, self.output_map()])

    @abc.abstractmethod
    def dof_receptance(self, frequency_hz, columns) -> np.ndarray:
        """The receptance of the structure's DOFs ``x`` to loads ``f = columns u``.

        Parameters
        ----------
        frequency_hz : array_like, shape (n_f,)
            Frequencies (Hz).
        columns : ndarray, shape (n, m)
            Where the loads act.

        Returns
        -------
        ndarray, shape (n_f, n, m), complex
        """

    def port_receptance(self, frequency_hz, reference_point=None) -> np.ndarray:
        """The receptance at the ports and outputs: ``P H(f) P^T`` with ``P``
        :meth:`port_map` (m/N, rad/N, m/(N m), rad/(N m)).

        Parameters
        ----------
        frequency_hz : array_like, shape (n_f,)
            Frequencies (Hz); an FRF structure's must lie on its grid.
        reference_point : array_like, shape (3,), optional
            G (space frame, m), for an interface at G.

        Returns
        -------
        ndarray, shape (n_f, n_rows, n_rows), complex
        """
        P = self.port_map(reference_point)
        return P @ self.dof_receptance(frequency_hz, P.T)

    @abc.abstractmethod
    def to_dict(self) -> dict:
        """The structure as plain data (its arrays by size only).

        Returns
        -------
        dict
        """


__all__ = ["Structure"]
