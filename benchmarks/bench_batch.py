"""The batch runner's speed beside the scalar offline runner's, measured in the same run
(``scripts/benchmark.sh --batch [--json FILE]``).

Real-time factor = simulated time over wall time, summed over the runs: the dense staircase under
Scheme 1 at the configured 1 kHz, the first ``--steps`` steps (the first corner and its turn on the
spot), perturbed plants from the repository's study (measurement noise, delays and all).

* ``offline_rtf``: the scalar offline runner, one run;
* ``first_call_s``: the first batch of the process (two runs, two steps): loading the compiled
  kernel from numba's cache, or compiling it when there is no cache yet;
* the batch runner in this process for each N of ``--sizes`` (its wall and CPU time);
* ``batch_rtf``: ``--workers`` Dask worker processes of a LocalCluster, each stepping one batch of
  the largest N, aggregate simulated time over the wall time from submission to the last result
  (after a warm-up batch on every worker);
  also for every worker count up to ``--workers`` (the scaling with the workers).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

from wmr_scenario.offline_runner import simulate
from wmr_scenario.scenario import load_scenario
from wmr_common.params import default_config_dir

from wmr_robustness.batch import BatchRunner
from wmr_robustness.study import load_study


def _batch(cfg, study, n: int, steps: int, offset: int = 0) -> tuple[float, float, float]:
    """(simulated s, wall s, CPU s) of one batch of ``n`` samples for ``steps`` steps."""
    runner = BatchRunner(cfg, study.samples_of(offset, offset + n))
    wall, cpu = time.perf_counter(), time.process_time()
    result = runner.run(max_steps=steps)
    return result.simulated_time, time.perf_counter() - wall, time.process_time() - cpu


def _worker_batch(cfg, study, n, steps, offset):
    return _batch(cfg, study, n, steps, offset)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='benchmark --batch', description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=1000, help='steps of each run (default 1000)')
    parser.add_argument('--sizes', default='16,256,1024,4096',
                        help='batch sizes N measured in this process (default 16,256,1024,4096)')
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1,
                        help='most Dask worker processes (default: the number of cores)')
    parser.add_argument('--json', default=None, metavar='FILE', help='write the figures as JSON')
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(',')]
        if args.steps < 1 or args.workers < 1 or min(sizes) < 1:
            raise ValueError
    except ValueError:
        print('benchmark: error: --steps, --workers and --sizes must be whole numbers >= 1',
              file=sys.stderr)
        return 2
    config = default_config_dir()
    cfg = load_scenario('dense', '1', config)
    study = load_study(os.path.join(config, 'studies', 'robustness.yaml'), config)
    out = {'scenario': 'dense staircase, Scheme 1, 1 kHz, perturbed samples of '
                       'config/studies/robustness.yaml', 'steps': args.steps, 'cpus': os.cpu_count()}

    wall = time.perf_counter()
    run = simulate(cfg, max_steps=args.steps, perturbation=study.sample(0))
    wall = time.perf_counter() - wall
    out['offline_rtf'] = len(run.data.t) * cfg.period / wall
    print(f'scalar offline runner: {out["offline_rtf"]:.1f}x real time (one run, '
          f'{args.steps} steps, {wall:.1f} s wall)')

    wall = time.perf_counter()
    _batch(cfg, study, 2, 2)
    out['first_call_s'] = time.perf_counter() - wall
    print(f'batch runner, first call: {out["first_call_s"]:.1f} s (the kernel from the cache, or '
          'its compilation)')
    out['scaling_n'] = []
    print('batch runner in one process:')
    for n in sizes:
        simulated, wall, cpu = _batch(cfg, study, n, args.steps)
        row = {'n': n, 'rtf_wall': simulated / wall, 'rtf_cpu': simulated / cpu, 'wall_s': wall}
        out['scaling_n'].append(row)
        print(f'  N = {n:5d}: {row["rtf_wall"]:7.0f}x real time (wall), {row["rtf_cpu"]:7.0f}x per '
              f'CPU second, {wall:.1f} s wall')

    from distributed import Client, LocalCluster
    n = max(sizes)
    out['scaling_workers'] = []
    print(f'batch runner on Dask workers (one batch of N = {n} per worker):')
    for workers in range(1, args.workers + 1):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=':0') as cluster, Client(cluster) as client:
            cfg_f, study_f = client.scatter([cfg, study], broadcast=True)
            client.run(_batch, cfg, study, 2, 2)  # warm-up: each worker imports and loads the kernel
            wall = time.perf_counter()
            futures = [client.submit(_worker_batch, cfg_f, study_f, n, args.steps, w * n,
                                     pure=False) for w in range(workers)]
            simulated = sum(f.result()[0] for f in futures)
            wall = time.perf_counter() - wall
        row = {'workers': workers, 'n': n, 'rtf': simulated / wall, 'wall_s': wall}
        out['scaling_workers'].append(row)
        print(f'  {workers} worker(s): {row["rtf"]:7.0f}x real time aggregate, {wall:.1f} s wall')
    out['batch_rtf'] = out['scaling_workers'][-1]['rtf']
    print(f'\nbatch_rtf {out["batch_rtf"]:.0f}x against offline_rtf {out["offline_rtf"]:.1f}x '
          f'({out["batch_rtf"] / out["offline_rtf"]:.0f} times)')
    load = os.getloadavg()
    out['load_average'] = list(load)
    print(f'load average during the run: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} '
          f'on {os.cpu_count()} cores')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(out, f, indent=2)
            f.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
