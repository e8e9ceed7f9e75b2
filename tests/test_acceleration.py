"""A policy acts; the simulator accelerates (objectives/mups/acceleration.py): a policy type's compiled
step, numba kernel and compiled surrogate adjoint are registered per exact type, beside the class, and the
simulator and the surrogate ask the registry, never the policy."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from objectives.mups import acceleration
from objectives.mups.compiled_kernels import reference_compiled_kernel
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import FunctionPolicy, ReferencePolicy


def test_the_reference_kernel_is_registered_with_the_class_alone():
    """Importing policy_api (and nothing of the simulator) registers the reference policy's kernel."""
    code = ("import sys; from objectives.mups.policy_api import ReferencePolicy; "
            "from objectives.mups import acceleration; from objectives.mups.policy import PolicyParams; "
            "assert 'objectives.mups.sim' not in sys.modules; "
            "k = acceleration.compiled_kernel(ReferencePolicy(PolicyParams())); print(k.key[0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "reference"


def test_a_subclass_does_not_inherit_its_base_kernel():
    class Tweaked(ReferencePolicy):
        name = "tweaked"

    obj = MupsObjective(policy=ReferencePolicy.from_task, threads=1, n_steps=5)
    tweaked = Tweaked(obj.policy.params)
    assert acceleration.compiled_kernel(obj.policy).key == ("reference", obj.policy.params)
    assert acceleration.compiled_kernel(tweaked) is None
    assert acceleration.actor_adjoint(obj.policy) is None and acceleration.actor_adjoint(tweaked) is None
    assert obj.simulator.path(tweaked, obj.base_design[None]) == ("python", "the 'tweaked' policy has no compiled kernel")


def test_a_traceable_policy_steps_through_act_and_another_has_no_compiled_step():
    zero = FunctionPolicy(lambda obs, d: obs.q * 0.0, traceable=True)
    step = acceleration.compiled_step(zero)
    assert step.state == () and step.advance is None
    assert acceleration.compiled_step(FunctionPolicy(lambda obs, d: obs.q * 0.0, traceable=False)) is None


@pytest.fixture
def registered():
    """Register types for one test and forget them after it."""
    added = []

    def register(policy_type, **forms):
        added.append(policy_type)
        acceleration.register(policy_type, **forms)

    yield register
    for t in added:
        acceleration._REGISTRY.pop(t, None)


def test_a_registered_kernel_runs_the_c_loop_with_the_same_trajectory(registered):
    """A subclass registered with the reference kernel runs the compiled loop; its rollout is the
    reference policy's bit for bit (the same kernel), and the Python loop's within rounding."""
    class Registered(ReferencePolicy):
        name = "registered"

    obj = MupsObjective(policy=ReferencePolicy.from_task, threads=1, n_steps=20)
    policy = Registered(obj.policy.params)
    design = obj.full_design(np.array([np.ones(4), [1.5, 0.9, 1.2, 1.5]]))
    python = obj.simulator.rollout(design, policy, 20)  # not registered yet: the Python loop
    registered(Registered, kernel=reference_compiled_kernel)
    assert obj.simulator.path(policy, design) == ("compiled", None)
    compiled = obj.simulator.rollout(design, policy, 20)
    reference = obj.simulator.rollout(design, obj.policy, 20)
    for field in ("base", "q", "qd", "action", "tau_spring_sim"):
        assert getattr(compiled, field).tobytes() == getattr(reference, field).tobytes(), field
        np.testing.assert_allclose(getattr(compiled, field), getattr(python, field), rtol=1e-9, atol=1e-9)
