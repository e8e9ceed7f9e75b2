"""UPS knee torque against the fact sheet's check table (§3.5), numpy and torch alike."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from objectives.mups.formulas.spring import spring_compression, spring_torque

Q = np.array([-1.3, -np.pi / 2, -1.8, -2.0, -2.2, -2.6])
TABLE = {  # design: (s in mm, tau in N·m) per knee angle of Q
    (4115, 0.138, 0.10, 0.02): ([0.050, 12.652, 24.571, 35.307, 45.684, 62.592],
                                [0.1261, 2.6030, 5.4053, 7.7522, 9.3663, 8.4017]),
    (8000, 0.11, 0.13, 0.02): ([3.893, 16.693, 28.469, 38.876, 48.815, 64.884],
                               [1.3795, 6.6773, 11.8962, 15.9751, 18.5527, 16.0978]),
    (8000, 0.10, 0.10, 0.02): ([-37.950, -25.348, -13.429, -2.693, 7.684, 24.592],
                               [0.0, 0.0, 0.0, 0.0280, 3.0630, 6.4175]),
}


@pytest.mark.parametrize("design", list(TABLE))
def test_check_table(design):
    s_mm, tau = TABLE[design]
    d = np.tile(np.array(design, float), (len(Q), 1))
    assert np.allclose(1000 * spring_compression(Q, d), s_mm, atol=1e-3)
    assert np.allclose(spring_torque(Q, d), tau, atol=1e-3)


def test_hardware_design_g20():
    d = np.array([5570, 0.135, 0.10, 0.02])
    assert spring_torque(np.array(-1.8), d) == pytest.approx(6.4232, abs=1e-3)
    assert spring_torque(np.array(-2.2), d) == pytest.approx(11.8455, abs=1e-3)


def test_torch_matches_numpy_and_is_differentiable():
    d = np.array([[4115, 0.138, 0.10, 0.02], [8000, 0.11, 0.13, 0.02], [8000, 0.10, 0.10, 0.02]])
    q = np.array([-1.8, -2.2, -2.2])
    dt = torch.tensor(d, dtype=torch.float64, requires_grad=True)
    tau = spring_torque(torch.tensor(q, dtype=torch.float64), dt)
    assert np.allclose(tau.detach().numpy(), spring_torque(q, d), rtol=0, atol=1e-12)
    tau.sum().backward()
    assert torch.isfinite(dt.grad).all() and (dt.grad[:, 0] > 0).all()
