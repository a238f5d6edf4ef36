"""Assemble a :class:`~premonitor.monitor.Monitor` from plain settings.

Defaults (CT): the ``paper-ct`` table's grid, 21 turn rates over [-0.6, 0.6]
rad/s (the 99th percentile of |turn rate| on the ALFA flights is 0.61 rad/s),
epsilon = 0.3, threshold = 0.95, horizons 2, 4,
6 s at h = 0.4 s, GPS sigmas 1.0 m and 0.5 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

from premonitor.estimation.grid import FilterConfig, GridBayesFilter, InputGrid
from premonitor.geometry.obstacles import ObstacleSet
from premonitor.models import get_forward_model
from premonitor.monitor.alerts import AlertConfig
from premonitor.monitor.monitor import Monitor, MonitorConfig
from premonitor.prediction.sampling import SamplingPredictor


@dataclass(frozen=True)
class MonitorSettings:
    """Everything needed to build a monitor (see module docstring for defaults).

    ``filter_noise``: ``"measurement"`` (the filter's residual sigmas are the
    measurement sigmas, the paper's setting), ``"innovation"``
    (:class:`~premonitor.estimation.noise.InnovationGridFilter`: both measurements'
    noise and the model-error floors ``model_error_position`` m /
    ``model_error_velocity`` m/s, the ALFA figure of
    :func:`~premonitor.estimation.noise.model_error_floors`), or ``"auto"``
    (innovation when the predictor is noise-aware, ``noise_k > 0``).
    """

    model: str = "ct"
    method: str = "sampling"
    h: float = 0.4
    horizons: tuple[float, ...] = (2.0, 4.0, 6.0)
    epsilon: float = 0.3
    threshold: float = 0.95
    turn_rate_range: tuple[float, float] = (-0.6, 0.6)
    grid_points: int = 21
    samples_per_point: int = 100
    seed: int = 0
    sigma_position: float = 1.0
    sigma_velocity: float = 0.5
    max_gap: float = 2.0
    table: str | None = None
    alerts: AlertConfig = AlertConfig()
    filter_noise: str = "auto"
    model_error_position: float = 0.0
    model_error_velocity: float = 0.15


def default_grid(model: str, settings: MonitorSettings) -> InputGrid:
    """The default input grid of ``model``."""
    if model == "ct":
        return InputGrid.linspace(*settings.turn_rate_range, settings.grid_points)
    if model == "dubins":
        return InputGrid.cell_centres((-0.5, -0.5), (0.5, 0.5), (20, 20))
    raise ValueError(f"unknown model {model!r}")


def build_monitor(obstacles: ObstacleSet, settings: MonitorSettings = MonitorSettings(), grid: InputGrid | None = None,
                  predictor=None) -> Monitor:
    """Build a monitor; ``predictor`` overrides ``settings.method`` when given.

    With ``method="reach"`` the table decides the input grid and the forward
    model; a table for another model or time step is refused.
    """
    forward = get_forward_model(settings.model)
    if predictor is None and settings.method == "reach":
        from premonitor.table.predictor import load_table_predictor
        if settings.table is None:
            raise ValueError("--method reach needs --table TABLE")
        predictor = load_table_predictor(settings.table, expect_model=settings.model, h=settings.h)
        grid = InputGrid(predictor.grid_points)
    elif predictor is None and settings.method == "sampling":
        predictor = SamplingPredictor(forward, settings.h, settings.samples_per_point, settings.seed)
    elif predictor is None:
        raise ValueError(f"unknown method {settings.method!r} (sampling or reach)")
    if grid is None and getattr(predictor, "grid_points", None) is not None:
        grid = InputGrid(predictor.grid_points)      # a table decides its grid
    grid = grid or default_grid(settings.model, settings)
    if settings.model == "ct":
        noise = (settings.sigma_position, settings.sigma_velocity) * 2
    else:
        noise = (settings.sigma_position, settings.sigma_position, settings.sigma_velocity, 0.05)
    config = FilterConfig(epsilon=settings.epsilon, measurement_noise=noise, max_gap=settings.max_gap)
    inner = getattr(predictor, "inner", predictor)
    innovation = settings.filter_noise == "innovation" or (
        settings.filter_noise == "auto" and float(getattr(inner, "noise_k", 0.0) or 0.0) > 0)
    if settings.filter_noise not in ("auto", "measurement", "innovation"):
        raise ValueError(f"filter_noise must be auto, measurement or innovation, got {settings.filter_noise!r}")
    if innovation and settings.model == "ct":
        from premonitor.estimation.noise import InnovationGridFilter
        filt = InnovationGridFilter(forward.model, grid, config, settings.model_error_position,
                                    settings.model_error_velocity)
    else:
        filt = GridBayesFilter(forward.model, grid, config)
    config = MonitorConfig(horizons=settings.horizons, threshold=settings.threshold,
                           sigma_position=settings.sigma_position, sigma_velocity=settings.sigma_velocity,
                           alerts=settings.alerts)
    return Monitor(filt, predictor, obstacles, config)
