"""Stopping what a user started (issue 11, points 1 and 2), with the real processes: Ctrl-C on
``scripts/experiment.sh`` (SIGINT to its whole process group, as a terminal sends it) or SIGTERM to
the script alone stops the current run's graph, closes its bag, leaves no process behind, keeps the
report of the runs that completed and exits 130; a node that is slow to stop after a run completed
does not turn the monitor's verdict into a failure."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_common.graph import write_parameter_file
from scenario_process import ROOT, ScenarioRun, alive, domain_id, ros_env, short_run_parameters

EXPERIMENT = ROOT / 'scripts' / 'experiment.sh'


def processes_naming(path: Path) -> list[str]:
    """The command lines of the processes that name ``path`` (every node of a run gets the run's
    scenario.yaml as a parameter file)."""
    out = subprocess.run(['pgrep', '-af', str(path)], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if 'pgrep' not in line]


def wait_for(condition, timeout: float, what: str, proc: subprocess.Popen):
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None or time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL) if proc.poll() is None else None
            stdout, stderr = proc.communicate()
            pytest.fail(f'{what} did not happen:\n{stdout}\n{stderr}')
        time.sleep(0.1)


def monitor_running(run_dir: Path) -> bool:
    log = run_dir / 'logs' / 'scenario_monitor.log'
    return log.exists() and '[monitor] running:' in log.read_text()


def start_experiment(tmp_path: Path, *schemes: str) -> tuple[subprocess.Popen, Path]:
    params = write_parameter_file(tmp_path / 'short.yaml', short_run_parameters())
    out = tmp_path / 'report'
    command = ['bash', str(EXPERIMENT), '--trajectory', 'polyline', '--params-file', str(params)]
    for scheme in schemes:
        command += ['--scheme', scheme]
    proc = subprocess.Popen(command + [str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ros_env(domain_id()), start_new_session=True)
    return proc, out


def test_ctrl_c_on_the_experiment_stops_the_run_and_keeps_the_completed_ones(tmp_path):
    proc, out = start_experiment(tmp_path, '2', '1')
    second = out / 'polyline-scheme1'
    wait_for(lambda: monitor_running(second), 400, 'the second run getting going', proc)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    stopped = time.monotonic()
    stdout, stderr = proc.communicate(timeout=60)
    took = time.monotonic() - stopped
    assert proc.returncode == 130, stdout + stderr
    assert 'Traceback' not in stdout + stderr
    assert not processes_naming(out), processes_naming(out)
    assert took < 30, f'{took:.1f} s to stop'
    # the interrupted run's bag is closed; the completed run is in the report, with its figures
    assert (second / 'bag' / 'metadata.yaml').exists()
    lines = [line for line in stderr.splitlines() if line.startswith('[experiment] interrupted')]
    assert len(lines) == 1 and 'report of the 1 completed run' in lines[0], stderr
    report = (out / 'report.md').read_text()
    assert 'interrupted' in report and '| polyline | 2 |' in report
    import json
    runs = json.loads((out / 'results.json').read_text())['runs']
    assert [(r['trajectory'], r['scheme'], r['completed']) for r in runs] == [('polyline', '2', True)]


def test_sigterm_to_the_experiment_alone_stops_the_run(tmp_path):
    proc, out = start_experiment(tmp_path, '1')
    first = out / 'polyline-scheme1'
    wait_for(lambda: monitor_running(first), 400, 'the run getting going', proc)
    os.kill(proc.pid, signal.SIGTERM)  # the script's process only: it passes the stop on
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    assert 'Traceback' not in stdout + stderr
    assert not processes_naming(out), processes_naming(out)
    assert (first / 'bag' / 'metadata.yaml').exists()
    assert re.search(r'^\[experiment\] interrupted \(SIGTERM\): no run had completed', stderr, re.M), stderr
    assert not (out / 'report.md').exists()


def test_a_node_slow_to_stop_after_completion_does_not_fail_the_run(tmp_path):
    straight = {'trajectory_generator': {'polyline.waypoints': [0.0, 0.0, 0.5, 0.0]}}  # 3.3 s
    with ScenarioRun(tmp_path / 'run', domain_id(), params=straight) as run:
        supervisor = None
        deadline = time.monotonic() + 400
        # Freeze the supervisor as soon as the monitor reports completion: it can then not answer
        # the SIGINT that run_scenario.sh sends once the plant has stopped.
        while 'complete at' not in run.log('scenario_monitor'):
            assert run.returncode is None and time.monotonic() < deadline, run.stderr
            if supervisor is None:
                supervisor = run.node_pids().get('supervisor')
            time.sleep(0.005)
        try:
            os.kill(supervisor, signal.SIGSTOP)
        except (ProcessLookupError, TypeError):
            pytest.skip('the supervisor had exited before it could be frozen')
        status = run.wait(timeout=120)
    assert status == 0, run.stdout + run.stderr
    assert re.search(r'note: supervisor was slow to stop after the run had completed', run.stdout)
    assert 'complete in' in run.stdout
    assert (run.out / 'bag' / 'metadata.yaml').exists()


def _two_workers(proc: subprocess.Popen) -> list[int]:
    """The PIDs of the offline experiment's two worker processes, once both are there (60 s at
    most)."""
    workers: list[int] = []
    deadline = time.monotonic() + 60
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        out = subprocess.run(['pgrep', '-P', str(proc.pid)], capture_output=True, text=True).stdout
        workers = [int(pid) for pid in out.split()]
    assert len(workers) == 2, f'no two workers: {proc.poll()} {workers}'
    return workers


def test_ctrl_c_on_the_offline_experiment_stops_its_workers_without_a_traceback(tmp_path):
    """The offline runs go two at a time on worker processes; Ctrl-C (SIGINT to the process group,
    workers included) ends the experiment with one line and 130, and no worker is left running.
    (Once in CI, 2026-12-25, the experiment had printed its line and not ended 30 s later; not
    reproduced since, alone or beside two busy loops: a failure now shows the process group and the
    experiment's stacks.)"""
    out = tmp_path / 'offline'
    proc = subprocess.Popen([sys.executable, '-X', 'faulthandler', '-m', 'wmr_analysis.experiment',
                             'offline', '--out', str(out), '--no-variants'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(1.0)
    workers = _two_workers(proc)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        stdout, stderr = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired as exc:  # say where it hangs and what holds the pipes, then end it
        group = subprocess.run(['ps', '-ww', '-o', 'pid,ppid,stat,wchan:24,etime,args', '-g',
                                str(proc.pid)], capture_output=True, text=True).stdout
        state = 'had exited'
        if proc.poll() is None:  # -X faulthandler: SIGABRT writes every thread's stack to stderr
            state = 'was still running'
            os.kill(proc.pid, signal.SIGABRT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever of its group is left
        except ProcessLookupError:
            pass
        _, rest = proc.communicate()
        raise AssertionError(f'not ended 30 s after SIGINT: the experiment {state}; its process '
                             f'group:\n{group}stdout: {exc.stdout!r}\nstderr: {exc.stderr!r}\nthen:\n{rest}'
                             ) from None
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1].startswith('experiment: interrupted (SIGINT)'), stderr
    assert 'Traceback' not in stderr
    time.sleep(0.5)
    assert not [pid for pid in workers if Path(f'/proc/{pid}').exists()], 'a worker is still running'


def test_an_offline_experiment_killed_outright_leaves_no_worker_running(tmp_path):
    """SIGKILL to the offline experiment gives its pool no shutdown at all: each worker gets
    SIGTERM from the kernel as the experiment dies (``PR_SET_PDEATHSIG``) and ends within seconds,
    in the middle of its run."""
    proc = subprocess.Popen([sys.executable, '-m', 'wmr_analysis.experiment', 'offline', '--out',
                             str(tmp_path / 'offline'), '--no-variants'], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    workers = _two_workers(proc)
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 10
    while [pid for pid in workers if alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [pid for pid in workers if alive(pid)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f'workers {left} outlived the experiment by 10 s'


@pytest.mark.parametrize('layout', ['processes', 'composed'])
def test_a_bring_up_killed_outright_leaves_no_node_running(tmp_path, layout):
    """SIGKILL to the bring-up itself gives it no chance to stop its children: the kernel sends
    each node SIGTERM as its starter dies (``PR_SET_PDEATHSIG``, wmr_common.entry), every node
    stops as on any SIGTERM within seconds, and the recorder closes its bag."""
    with ScenarioRun(tmp_path / 'run', domain_id(), scheme='2', layout=layout) as run:
        run.wait_for_sim_time(0.5)
        pids = run.node_pids()
        assert {'recorder', 'scenario_monitor'} <= set(pids), pids
        os.kill(run.pid, signal.SIGKILL)
        run.process.wait(timeout=30)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(alive(p) for p in pids.values()):
            time.sleep(0.1)
        assert not [n for n, p in pids.items() if alive(p)], processes_naming(run.out)
    assert (run.out / 'bag' / 'metadata.yaml').exists()



def test_a_node_waits_at_its_start_gate_and_ends_without_joining_the_domain_when_it_closes():
    """The bring-up starts its processes behind start gates while it looks for another graph
    (wmr_common.entry.wait_at_gate): a node waits there imported, off the domain, joins it when
    one byte opens its gate, and ends with status 0, having joined nothing, when the gate closes
    without one (a refused run)."""
    from rclpy.node import Node

    from wmr_bringup.run import executable
    from wmr_bringup.spec import RunConfig, graph_of
    from wmr_common.graph import Graph
    plant = graph_of(RunConfig('', '1', str(ROOT / 'config'))).node('plant')
    domain = domain_id()

    def start():
        read_end, gate = os.pipe()
        env = dict(ros_env(domain), WMR_START_GATE=str(read_end))
        process = subprocess.Popen([executable(plant.package, plant.executable),
                                    *plant.ros_arguments()], env=env, pass_fds=(read_end,),
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        os.close(read_end)
        return process, gate

    closed, closed_gate = start()
    opened, opened_gate = start()
    with Graph(domain_id=domain) as graph:
        watcher = graph.add(Node, node_name='gate_watcher')
        graph.spin_for(4.0)  # imported by now, and discovered if it had joined
        assert closed.poll() is None and opened.poll() is None
        assert 'plant' not in watcher.get_node_names()
        os.close(closed_gate)
        assert closed.wait(timeout=30) == 0
        assert 'lockstep' not in closed.stdout.read()  # the node was never built
        os.write(opened_gate, b'1')
        os.close(opened_gate)
        graph.spin_until(lambda: 'plant' in watcher.get_node_names(), 30.0, 'the plant on the graph')
        opened.send_signal(signal.SIGTERM)
        assert opened.wait(timeout=30) == 0
