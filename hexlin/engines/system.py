"""One interface for every linear system hexlin evaluates.

A :class:`LinearSystem` is anything with inputs and outputs named by the signal tables
of :mod:`hexlin.conventions` and a linear time-invariant realisation: the isolator on
rigid ground (:class:`hexlin.engines.model.LinearModel`, either engine), the isolator
coupled to a flexible structure, a batch of designs. As python-control keeps
``StateSpace``, ``TransferFunction`` and ``FrequencyResponseData`` behind one ``LTI``
base, every analysis (budget, design, command lines, time-domain planning) talks to this
interface and not to a particular class.
"""

from __future__ import annotations

import abc

import numpy as np


class LinearSystem(abc.ABC):
    """The interface of a linear system: signals in, signals out, H(f), poles, modes.

    Subclasses implement the abstract methods; :meth:`damping_ratios` and
    :meth:`to_frd` follow from them.
    """

    @abc.abstractmethod
    def transfer_matrix(self, frequency_hz, inputs=None, outputs=None):
        """H(f): outputs per unit input on a frequency grid.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz), finite and non-negative.
        inputs, outputs : str or sequence of str, optional
            Signal groups or names (:mod:`hexlin.conventions`); None: the system's
            default plant.

        Returns
        -------
        hexlin.results.response.FrequencyResponse
            ``H[k, i, j]``: output ``i`` per unit input ``j`` at ``frequency_hz[k]``.
        """

    @abc.abstractmethod
    def state_space(self, inputs=None, outputs=None):
        """The plant as a python-control state space.

        Parameters
        ----------
        inputs, outputs : str or sequence of str, optional
            As in :meth:`transfer_matrix`.

        Returns
        -------
        control.StateSpace
        """

    @abc.abstractmethod
    def poles(self) -> np.ndarray:
        """Poles (rad/s) of the realisation, sorted by magnitude.

        Returns
        -------
        ndarray, complex
        """

    @abc.abstractmethod
    def natural_frequencies(self) -> np.ndarray:
        """Natural frequencies (Hz), sorted.

        Undamped where ``M`` and ``K`` exist: ``sqrt(w2) / 2 pi`` for ``K v = w2 M v``,
        the damping left out (so a rigid-ground model and a coupled one compare like
        with like); with gyroscopic terms (a turning rotor) the undamped gyroscopic
        frequencies (``M q'' + Omega G q' + K q = 0``). A subclass without ``M`` and
        ``K`` says in its docstring what it returns instead. The damped frequencies
        are the moduli of :meth:`poles`, their damping :meth:`damping_ratios`.

        Returns
        -------
        ndarray
        """

    @abc.abstractmethod
    def modes(self):
        """The modes, with frequencies, shapes and energy shares.

        Returns
        -------
        hexlin.results.modes.Modes or a subclass
        """

    @abc.abstractmethod
    def high_frequency_limit(self) -> np.ndarray:
        """The exact limit of H as f -> infinity of the default plant.

        Returns
        -------
        ndarray, shape (n_out, n_in)
        """

    @abc.abstractmethod
    def save(self, path, inputs=None, outputs=None):
        """Write the plant's state space to ``path`` (``.npz`` or ``.mat``).

        Parameters
        ----------
        path : str or os.PathLike
            Output file.
        inputs, outputs : str or sequence of str, optional
            As in :meth:`transfer_matrix`.
        """

    def damping_ratios(self) -> np.ndarray:
        """Damping ratio ``-Re lambda / |lambda|`` of each oscillatory pole (imaginary part
        > 0), sorted by ``|lambda|``.

        For a proportionally damped system (``C = a M + b K``) these are the modal
        ratios ``a / (2 w) + b w / 2`` (``c / (2 sqrt(k m))`` for one oscillator); with
        non-proportional or gyroscopic terms they are the poles' ratios, and a mode
        damped beyond critical (two real poles) has none.

        Returns
        -------
        ndarray
        """
        p = self.poles()
        osc = p[p.imag > 0]
        osc = osc[np.argsort(np.abs(osc), kind="stable")]
        return -osc.real / np.abs(osc)

    def to_frd(self, frequency_hz, inputs=None, outputs=None):
        """H(f) as a python-control ``FrequencyResponseData``.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz).
        inputs, outputs : str or sequence of str, optional
            As in :meth:`transfer_matrix`.

        Returns
        -------
        control.FrequencyResponseData
        """
        return self.transfer_matrix(frequency_hz, inputs=inputs, outputs=outputs).to_frd()
