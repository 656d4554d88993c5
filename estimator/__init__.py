"""torque-contact estimator: where and how hard a robot is touched, from joint torques.

Pure math on numpy, Pinocchio and nlopt (Likar & Zlajpah 2014, reconstructed in
shared/reference/method.md)::

    from estimator import RobotModel, ContactEstimator
    robot = RobotModel.from_mjcf("assets/lwr7/lwr7.xml")
    est = ContactEstimator(robot, noise_std=0.05)   # or (robot, EstimatorOptions(...))
    e = est.estimate(q, tau_ext)   # global search, no memory; None when no contact
    e = est.update(q, tau_ext)     # tracking: global on onset, local afterwards

The modules, lowest first (each imports only modules before it): errors, options, model,
objective, results (the result dataclasses and ReasonCode), search, tolerance, ambiguity,
cone, pair, reasons (the reason rules), multi (one contact or two), judge (the global
search and the results), detection, tracker (``update``'s state and steps), estimator
(ContactEstimator); observer and verdict (one word, sentence and links per estimate,
for every surface that shows one) beside them.
"""

from .detection import ContactDetector as ContactDetector
from .detection import DetectionThresholds as DetectionThresholds
from .errors import EstimatorError as EstimatorError
from .errors import ModelError as ModelError
from .estimator import ContactEstimator as ContactEstimator
from .model import BackboneState as BackboneState
from .model import RobotModel as RobotModel
from .model import Segment as Segment
from .observer import MomentumObserver as MomentumObserver
from .observer import tau_ext_from_dynamics as tau_ext_from_dynamics
from .options import FORCE_MODELS as FORCE_MODELS
from .options import LOCAL_METHODS as LOCAL_METHODS
from .options import METHODS as METHODS
from .options import EstimatorOptions as EstimatorOptions
from .results import REASON_CODES as REASON_CODES
from .results import Candidate as Candidate
from .results import Contact as Contact
from .results import ContactEstimate as ContactEstimate
from .results import Landscape as Landscape
from .results import PairLandscape as PairLandscape
from .results import Reason as Reason
from .results import ReasonCode as ReasonCode
from .verdict import Verdict as Verdict
from .verdict import Word as Word
from .verdict import verdict as verdict

__all__ = [
    "BackboneState",
    "Candidate",
    "Contact",
    "ContactDetector",
    "ContactEstimate",
    "ContactEstimator",
    "DetectionThresholds",
    "EstimatorError",
    "EstimatorOptions",
    "FORCE_MODELS",
    "LOCAL_METHODS",
    "Landscape",
    "METHODS",
    "ModelError",
    "MomentumObserver",
    "PairLandscape",
    "REASON_CODES",
    "Reason",
    "ReasonCode",
    "RobotModel",
    "Segment",
    "Verdict",
    "Word",
    "tau_ext_from_dynamics",
    "verdict",
]
