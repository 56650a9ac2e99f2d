"""One root exception and one subclass per package, so callers can catch by stage.

Only the CLI turns these into exit codes; library code raises, never calls sys.exit.
"""


class SkytwinError(Exception):
    """Root of every error skytwin raises on purpose."""


class ConfigError(SkytwinError, ValueError):
    """A scenario or option value is invalid; the message names the field path and value."""


class CheckError(SkytwinError, ValueError):
    """An array or value failed a shape, dtype, range or finiteness check."""


class SceneError(SkytwinError):
    """skytwin.scene: building or exporting the playground failed."""


class RenderError(SkytwinError):
    """skytwin.render: the GL backend or a render failed."""


class VehicleError(SkytwinError):
    """skytwin.vehicle: dynamics, controller or trajectory problem."""


class SensorError(SkytwinError):
    """skytwin.vehicle sensors: IMU/GPS/mag/baro model problem."""


class DatasetError(SkytwinError):
    """skytwin.io: a dataset is malformed, missing, or would be overwritten."""


class VioError(SkytwinError):
    """skytwin.vio: visual-inertial odometry failure."""


class FusionError(SkytwinError):
    """skytwin.fusion: pose-graph or EKF failure."""


class LinkError(SkytwinError):
    """skytwin.twin_link: MAVLink transport problem."""


class EvalError(SkytwinError):
    """skytwin.eval: metrics or report problem."""


class BatchError(SkytwinError):
    """skytwin.batch: a batch run, its manifest or one of its sequences failed."""


class StudyError(SkytwinError):
    """skytwin.study: a study, its manifest or one of its cells failed."""
