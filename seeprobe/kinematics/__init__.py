"""Kinematics of the five-axis platform: SE(3) helpers, the model ``S = F(Q, Φ)`` with ISO
230-7 named errors, inverse kinematics, identification (Eq. 15–20) and pose planning
(Eq. 13–14), validation errors (Eq. 21–22). Imports no other seeprobe package (but conventions)."""

from seeprobe.kinematics.identification import (
    Identifiability,
    IdentificationError,
    IdentificationResult,
    check_pose_set,
    free_mask,
    identifiability,
    identify,
    jacobian,
    parameter_table,
    residuals,
)
from seeprobe.kinematics.inverse import (
    UnreachablePose,
    inverse_closed_form,
    plan_focus_poses,
    position_map,
)
from seeprobe.kinematics.model import (
    MERGED_INTO,
    MOTOR_COLUMNS,
    NAMES,
    PARAMETERS,
    PlatformGeometry,
    default_status,
    forward,
    limit_violations,
    phi_from_report,
    phi_to_report,
)
from seeprobe.kinematics.planning import (
    PlanningError,
    PosePlan,
    plan_circle,
    plan_identification,
    validation_errors,
)
from seeprobe.kinematics.se3 import pose_errors, pose_residual

__all__ = ["IdentificationError", "IdentificationResult", "Identifiability", "MERGED_INTO",
           "MOTOR_COLUMNS", "NAMES", "PARAMETERS", "PlanningError", "PlatformGeometry", "PosePlan",
           "UnreachablePose", "check_pose_set", "default_status", "forward", "free_mask",
           "identifiability", "identify", "inverse_closed_form", "jacobian",
           "limit_violations", "parameter_table", "phi_from_report", "phi_to_report", "plan_circle",
           "plan_focus_poses", "plan_identification", "pose_errors", "pose_residual",
           "position_map", "residuals", "validation_errors"]
