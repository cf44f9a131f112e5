"""The benchmark suite behind ``anytimefusion bench``: a folder of the checkout, not part of the
installed package.

* :mod:`benchmarks.workloads`: seeded synthetic frames and tracker scans;
* :mod:`benchmarks.timing`: timers (wall and thread CPU), percentiles, the growth exponent;
* :mod:`benchmarks.stages`: Stages I-IV, both Hungarian baselines, our tracker and the Stone
  Soup one, in one process;
* :mod:`benchmarks.services`: the services as processes through a real router (latency,
  replay speed, CPU and memory);
* :mod:`benchmarks.report`: targets, the table, the JSON file and ``--compare``;
* :mod:`benchmarks.suite`: runs all of it for the command.

The scripts beside them (``bench_load.py``, ``bench_calibration.py``, ``calib_autocal.py``,
``eval_ipm.py``) run on their own: ``python benchmarks/<script>.py --help``.
"""
