"""Front ends: the command lines ``python -m hexlin.bode``, ``hexlin.plateau``,
``hexlin.budget``, ``hexlin.campbell``, ``hexlin.correlate`` and ``hexlin.design``.

Each states its parser and the work on the parsed arguments; its ``run(argv) -> status``
and ``main(argv)`` come from :func:`hexlin.cli.common.entry_points`, and ``main`` runs
behind :func:`hexlin.cli.common.main`, which turns errors into one line and an exit
status. ``hexlin/bode.py``, ``hexlin/plateau.py`` and the packages' ``__main__`` modules
only make them runnable with ``python -m``.
"""
