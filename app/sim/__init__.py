r"""The MuJoCo simulator: what a torque-sensing robot would measure when it is touched.

Three things live here (:mod:`.static` and :mod:`.scenario`), all on MuJoCo's own kinematics
and dynamics so that they check the estimator (which uses Pinocchio) along an independent code path:

* :class:`StaticSim`: the joint torques ``tau_ext = J^T F`` [N m] of a force F [N] at a world
  point on a link, computed with ``mujoco.mj_applyFT``.
* :func:`add_noise`: white Gaussian sensor noise, by SNR in dB (MATLAB's
  ``awgn(x, snr_db, 'measured')``) or by a fixed standard deviation.
* :class:`ObstacleScenario`: an arm following a smooth joint trajectory under a
  computed-torque controller into a fixed vertical post, twice (the default trajectory and
  post: the robot's profile, :data:`app.robots.PROFILES`; lwr7 slides along the post, the
  Panda presses link5, then link4).
  Each control step gives what a real robot gives (q, qd, the motor torques), the output of
  the observer the caller passes in (the estimator's momentum observer, see
  :func:`app.sim.observed.momentum_observer`: the simulator itself knows no estimator), and the
  ground truth of the contact (point, force on the robot, link, ``J^T F``).

Sign convention (as in :mod:`estimator.observer`): ``M qdd + C qd + g = tau_motor + tau_ext``
with ``tau_ext = J_c^T F`` and F the force *acting on the robot*.

The ground truth of a contact in the estimator's coordinates (``s``, ``phi``, the axis and
surface points), to score estimates against, is :mod:`app.truth`.
"""

from .scenario import DEFAULT_OBSERVER_GAIN as DEFAULT_OBSERVER_GAIN
from .scenario import OBSTACLE_GEOM as OBSTACLE_GEOM
from .scenario import Contact as Contact
from .scenario import MinJerkTrajectory as MinJerkTrajectory
from .scenario import ObstacleScenario as ObstacleScenario
from .scenario import Post as Post
from .scenario import RunStats as RunStats
from .scenario import Step as Step
from .scenario import contact_intervals as contact_intervals
from .static import GeomPose as GeomPose
from .static import MujocoWarning as MujocoWarning
from .static import SimError as SimError
from .static import StaticSim as StaticSim
from .static import add_noise as add_noise
from .static import point_geom_distance as point_geom_distance
