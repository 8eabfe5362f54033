"""The analysis layer: the paper's three criteria, resumable sweeps and the reproduction report.

It sits above the engine core and the planners (docs/architecture.md): it plans walks with
:mod:`planners`, solves them with the engine, and judges them by stability (sec. 4), maximum speed
(sec. 5) and energy (sec. 6). Only the CLI imports it. Modules: :mod:`.criteria`, :mod:`.sweep`,
:mod:`.report`.
"""
