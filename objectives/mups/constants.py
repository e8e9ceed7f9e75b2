"""MUPS v2 names and numbers in one place (facts §1, §2, §4, §5); everything else imports them."""
from __future__ import annotations

from pathlib import Path

import numpy as np

MODEL_XML = Path(__file__).with_name("mups_v2.xml")

# Rates (facts §1.6): 200 Hz physics, action held for 4 physics steps, 50 Hz control.
PHYSICS_DT = 0.005
DECIMATION = 4
CONTROL_DT = PHYSICS_DT * DECIMATION  # 0.02 s
N_STEPS = 100  # control steps of one design rollout (facts §5)
WARMUP_STEPS = 1  # zero-action control steps between reset and step 0

# Reset (facts §1.6): base (x, z, pitch) and joint angles [Hip, Knee].
BASE0 = (0.0, 0.30, 0.0)
Q0 = np.array([0.9, -1.8])

# Actuation (facts §2).
ACTION_CLIP = 6.0
ACTION_SCALE = 0.25
TORQUE_CLIP = 35.0
ARMATURE = 0.01  # kg·m² on Hip and Knee
GAINS_SIM_ORIGINAL = (35.0, 1.5)  # the original simulator PD (K_p, K_d)
GAINS_OBJECTIVE = (40.0, 1.0)  # the original objective / surrogate PD

# Heating energy (facts §5).
MOTOR_R = 0.17  # Ω
MOTOR_KT = 0.945  # N·m/A

# Design (facts §4): physical = normalised × nominal.
PARAM_NAMES = ("k_s", "l_0", "l_r", "l_c")
PARAM_UNITS = ("N/m", "m", "m", "m")
PARAM_LABELS = ("$k_s$", "$l_0$", "$l_r$", "$l_c$")  # axis labels (matplotlib math text)
DESIGN_NOMINAL = np.array([4115.0, 0.138, 0.10, 0.02])
BOUNDS_LOWER = np.array([0.2, 0.7, 0.8, 1.0])
BOUNDS_UPPER = np.array([2.2, 1.2, 1.4, 2.0])
X0_PHYSICAL_4D = (8000.0, 0.11, 0.13, 0.02)
X0_PHYSICAL_SLICE = (8000.0, 0.10)

# Contacts and termination (facts §1.4).
FOOT_CONTACT_FORCE = 1.0  # N, vertical force for the foot "in contact"
TERMINATION_FORCE = 1.0  # N, net contact force norm on a termination body
TERMINATION_BODIES = ("Torso", "Front_Weight", "Back_Weight", "Thigh", "Shank")

# UPS linkage lengths (m), facts §3.2 (the thigh length L3 is THIGH_LENGTH).
L1_PARALLELOGRAM = 0.03
L5_SLIDER_OFFSET = 0.01
L6_SLIDER_SHIFT = 0.003

# The original code's Kino-SRB constants (facts §6, §10.3).
SRB_MASS_ORIGINAL = 2.5  # kg (the URDF total is TOTAL_MASS)
SRB_PITCH_INERTIA_ORIGINAL = 0.05  # kg·m² (the URDF gives ≈ 0.059)
SRB_CONTACT_HEIGHT = 0.008  # m, foot z at or below which the SRB's foot is in contact

# Robot facts used by the tests and the controller's model.
TOTAL_MASS = 1.9498
THIGH_LENGTH = 0.22
SHANK_FOOT_LENGTH = 0.22
FOOT_OFFSET_ANGLE = -0.0873  # the shank-to-foot vector's tilt about y from the shank's -z (rad)
FOOT_RADIUS = 0.02
GRAVITY = 9.81
