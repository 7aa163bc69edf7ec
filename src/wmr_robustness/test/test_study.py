"""The study file: validation (one message naming the key, exit 2 from the command) and sampling
(each sample from the seed and its index alone, within its distribution)."""
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from wmr_scenario.perturbation import FIELDS
from wmr_robustness.monte_carlo import main
from wmr_robustness.study import StudyError, load_study, parse_study

ROOT = Path(__file__).resolve().parents[3]
STUDY = ROOT / 'config' / 'studies' / 'robustness.yaml'
CONFIG = ROOT / 'config'


def base(**changes):
    data = {'schemes': ['1'], 'trajectories': ['dense'], 'samples': 10, 'seed': 5,
            'perturbations': {'mass_scale': {'uniform': [0.8, 1.2]},
                              'initial_x': {'normal': [0.0, 0.02]},
                              'torque_delay': {'integers': [0, 2]},
                              'torque_bound': {'choice': [0.5, float('inf')]}}}
    data.update(changes)
    return data


def test_the_repository_study_is_valid_and_perturbs_every_field_it_documents():
    study = load_study(str(STUDY), str(CONFIG))
    assert set(study.distributions) == set(FIELDS)
    # every scheme the main job compares (config/experiment.yaml), on both staircases
    experiment = yaml.safe_load((CONFIG / 'experiment.yaml').read_text())
    assert list(study.schemes) == [str(s) for s in experiment['experiment']['schemes']]
    assert set(study.trajectories) == {'dense', 'sparse'}
    text = STUDY.read_text()
    for name in FIELDS:
        assert f'{name}:' in text


def test_a_sample_depends_on_the_seed_and_its_index_only():
    study = parse_study(base())
    bigger = parse_study(base(samples=1000, batch_size=3))
    assert study.samples_of(0, 10)[7] == study.sample(7) == bigger.samples_of(5, 9)[2]
    assert parse_study(base(seed=6)).sample(7) != study.sample(7)
    assert study.sample(7).noise_key == (5, 7, 1)


def test_changing_one_distribution_leaves_the_other_fields_as_they_were():
    study = parse_study(base())
    changed = base()
    changed['perturbations'] = dict(changed['perturbations'], mass_scale={'uniform': [1.0, 2.0]})
    other = parse_study(changed)
    for i in range(5):
        a, b = study.sample(i), other.sample(i)
        assert (a.initial_x, a.torque_delay, a.torque_bound) == (b.initial_x, b.torque_delay,
                                                                 b.torque_bound)
        # the same uniform number mapped onto the other interval
        assert (b.mass_scale - 1.0) / 1.0 == pytest.approx((a.mass_scale - 0.8) / 0.4, rel=1e-12)


def test_the_draws_follow_their_distributions():
    study = parse_study(base(samples=4000))
    draws = study.samples_of(0, 4000)
    mass = np.array([p.mass_scale for p in draws])
    assert mass.min() >= 0.8 and mass.max() < 1.2
    assert mass.mean() == pytest.approx(1.0, abs=0.005)  # 4 standard errors of U(0.8, 1.2)
    x = np.array([p.initial_x for p in draws])
    assert x.mean() == pytest.approx(0.0, abs=0.0013) and x.std() == pytest.approx(0.02, rel=0.05)
    delays = np.bincount([p.torque_delay for p in draws])
    assert len(delays) == 3 and all(abs(c - 4000 / 3) < 120 for c in delays)
    bounds = {p.torque_bound for p in draws}
    assert bounds == {0.5, math.inf}
    untouched = {p.coulomb_scale for p in draws}
    assert untouched == {1.0}


@pytest.mark.parametrize('changes, key', [
    ({'sample': 3}, 'sample'),
    ({'samples': 0}, 'samples'),
    ({'samples': 2.5}, 'samples'),
    ({'seed': -1}, 'seed'),
    ({'schemes': []}, 'schemes'),
    ({'trajectories': ['moon']}, 'trajectories'),
    ({'batch_size': 0}, 'batch_size'),
    ({'perturbations': {'mass': {'uniform': [1, 2]}}}, 'perturbations.mass'),
    ({'perturbations': {'mass_scale': {'normal': [1, 0.1]}}}, 'perturbations.mass_scale'),
    ({'perturbations': {'mass_scale': {'uniform': [1.2, 0.8]}}}, 'perturbations.mass_scale'),
    ({'perturbations': {'mass_scale': {'uniform': [0.0, 0.8]}}}, 'perturbations.mass_scale'),
    ({'perturbations': {'torque_delay': {'integers': [-1, 2]}}}, 'perturbations.torque_delay'),
    ({'perturbations': {'torque_delay': {'uniform': [0, 1.5]}}}, 'perturbations.torque_delay'),
    ({'perturbations': {'noise_speed': {'uniform': [-0.1, 0.1]}}}, 'perturbations.noise_speed'),
    ({'perturbations': {'initial_x': {'gauss': [0, 1]}}}, 'perturbations.initial_x'),
])
def test_bad_values_are_refused_naming_the_key(changes, key):
    with pytest.raises(StudyError, match=f': {key}: '):
        parse_study(base(**changes), 'study.yaml')


def test_the_command_refuses_a_bad_study_with_one_line_and_status_2(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(base(schemes=['no_such_scheme'])))
    assert main(['--study', str(bad), '--out', str(tmp_path / 'out'), '--config', str(CONFIG)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no_such_scheme' in err[0] and err[0].startswith('monte_carlo: error:')
    (tmp_path / 'broken.yaml').write_text('schemes: [1\n')
    assert main(['--study', str(tmp_path / 'broken.yaml'), '--out', str(tmp_path / 'o')]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(['--study', str(tmp_path / 'missing.yaml'), '--out', str(tmp_path / 'o')]) == 2
    assert 'cannot read' in capsys.readouterr().err


def test_the_command_refuses_a_trajectory_outside_the_study(capsys):
    assert main(['--study', str(STUDY), '--out', 'unused', '--trajectory', 'circle']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--trajectory circle' in err[0]
