"""The MPC teacher: clean labels under noisy execution, a student's own states, energy near the MPC."""

from __future__ import annotations

import numpy as np

from offline.common.config import TeacherConfig
from offline.common.types import Spec
from offline.executors import make_executor
from offline.stages.teacher import Student, TeacherTask, run_teacher, teacher_pool
from plant.spec import get_family

SPEC = Spec.make({"server_units": 125.0}, {"temperature_setpoint": 24.0})
CHEAP = TeacherConfig(kind="mpc", samples=12, iters=2, elites=3)


def _task(**kw):
    base = dict(
        family="a",
        interface=get_family("a").with_previous_actions(),
        plant="nominal",
        specs=(SPEC,),
        spec_index=(0, 0),
        seeds=(5, 5),
        seed_index=(0, 0),
        noise=(0.0, 0.3),
        days=0.5,
        initial_spread=(3.0, 3.0),
        teacher=CHEAP,
        energy_weight=1.0,
        water_weight=0.0,
        noise_seed=1,
    )
    base.update(kw)
    return TeacherTask(**base)


def test_labels_are_the_teachers_and_recover_from_a_hot_start():
    """Both envs start 3 C above the setpoint; the teacher's labels cool (supply setpoint well below the
    zone), the noisy env's executed actions differ, and its labels still come from the teacher."""
    out = run_teacher(_task())
    fam = get_family("a").with_previous_actions()
    assert out["obs"].shape == (2 * 48, len(fam.observations)) and out["action"].shape == (96, 2)
    obs = fam.obs_to_physical(out["obs"])
    lab = get_family("a").action_to_physical(out["action"])
    first = lab[:2, 0]
    assert (first < obs[:2, 0] - 6.0).all()  # cold supply air while the zone is 3 C hot
    # the previous-action inputs are what was executed: env 1 (noisy) differs from its labels
    executed = obs[2::2][:, -2]
    labelled = lab[1:-1:2][:, 0][: len(executed)]
    assert np.abs(executed - labelled).max() > 0.5
    assert np.abs(obs[2::2, -2] - lab[0:-2:2, 0]).max() < 1e-3  # env 0 executes its labels exactly
    # by the end the zone is back near the setpoint, inside the band
    assert abs(obs[-2, 0] - 24.0) < 1.0


def test_student_executes_and_the_pool_has_every_episode():
    """A pool over two plants with the plant-context input: each episode's input is its plant's airflow."""
    fam = get_family("a").interface(True, {"airflow_per_it_kw": (0.1, 0.5)})
    from offline.common.policy import main_policy_spec

    mspec = main_policy_spec(fam, (8, 8))
    student = Student("hyper", mspec=mspec, thetas=np.zeros((1, mspec.n_params), dtype=np.float32))
    ex = make_executor("serial", 1, None)
    pool = teacher_pool(
        fam, [SPEC], ["nominal", "z1-airflow-low"], 1, [0.0, 0.15], 0.25, (-0.5, 0.5), CHEAP, (1.0, 0.0), 3,
        ex, student=student,
    )  # fmt: skip
    assert len(pool) == 2 * 24 and set(pool.noise_std.tolist()) == {0.0, np.float32(0.15)}
    # the zero-theta student always asks for the middle of each range; the labels do not
    phys = fam.obs_to_physical(pool.obs)
    assert np.allclose(phys[pool.t > 0][:, -2], 0.65, atol=0.2)
    assert pool.action.std(axis=0).max() > 0.05
    # plant context: 25 kg/s (nominal) and 0.65 x 25 kg/s (z1-airflow-low) over 125 kW of servers
    assert sorted(set(np.round(phys[:, -1], 4).tolist())) == [round(0.65 * 0.2, 4), 0.2]
