"""Parameter sweeps: many runs of one configuration, stacked into one :class:`xarray.Dataset`.

A sweep is a base run configuration plus *axes*, dotted keys mapped to lists of values
(``{"model.spacing": [0.5, 1.0, 2.0], "model.sigma": [0.08, 0.12]}``).  The cases are the
product of the lists, in C order (the last axis varies fastest); each case is the base
configuration with that case's values put in, validated with :func:`coaxflow.config.parse_config`,
and run by :func:`coaxflow.simulation.run`.

The result holds every run variable stacked along one dimension per axis, named after the key's
last part (``model.spacing`` → ``spacing``), then the run's own dimensions (``t``, ``r``, ...);
the trimmed pitch ``theta_U``/``theta_L`` and the delay ``delay`` of each case; ``status``
(``"ok"`` or ``"failed"``) and ``message`` per case.  Failed cases hold NaN.

Execution (see ``docs/sweeps.md``): local worker processes by default; a Dask distributed
scheduler when ``scheduler`` is given (dask is imported only then).  Cases go to the workers in
batches; a worker process lives for the whole sweep, so imports, compiled kernels and matrix
caches are paid once per worker.  With ``checkpoint`` (a directory), every finished case is saved
at once as one small file, written atomically, and ``resume=True`` picks up where a killed sweep
stopped.

The modules, each one concern:

* :mod:`.plan`: the axes, their labels, the validated cases and the fingerprint
  (:func:`plan_sweep`, :func:`load_sweep`, :func:`with_overrides`);
* :mod:`.case`: the one case runner (:func:`evaluate_case`, also used by
  :func:`coaxflow.dataset.sample_cases`) and a case's record;
* :mod:`.checkpoint`: the checkpoint directory's format, loading and validating it;
* :mod:`.backends`: this process, local worker processes, a Dask cluster;
* :mod:`.stack`: the records stacked into one Dataset;
* :mod:`.progress` and :mod:`.engine`: the entry point :func:`sweep` and its progress.
"""

from coaxflow.sweep.backends import default_workers
from coaxflow.sweep.case import CaseReduction, evaluate_case, one_blas_thread, run_case
from coaxflow.sweep.checkpoint import CheckpointError
from coaxflow.sweep.engine import auto_batch_size, sweep
from coaxflow.sweep.plan import CHECKPOINT_FORMAT, RESERVED_NAMES, Axis, SweepPlan, load_sweep, plan_sweep, with_overrides

__all__ = ["sweep", "load_sweep", "plan_sweep", "SweepPlan", "Axis", "CheckpointError", "CHECKPOINT_FORMAT",
           "with_overrides", "CaseReduction", "evaluate_case", "run_case", "one_blas_thread", "RESERVED_NAMES", "auto_batch_size",
           "default_workers"]
