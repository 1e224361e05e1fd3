"""Shared coarse models for the Part I crack tests (session scope: meshed and factorised once)."""

import pytest

from contact_model.crack import rolling
from contact_model.crack.config import CrackConfig

# Coarse but converged enough for the checks: 0.5 mm surface elements (0.25 mm node spacing), a short
# rolling window; the production defaults are twice as fine with a longer window.
COARSE = dict(surface_size=0.5e-3, step=0.25e-3, x_start=-15e-3, x_end=35e-3, contact_halfwidth=10e-3)


@pytest.fixture(scope="session")
def coarse_cfg() -> CrackConfig:
    return CrackConfig().with_(**COARSE)


@pytest.fixture(scope="session")
def coarse_models(coarse_cfg):
    # the wheel kernel is built for the coarser 0.5 mm step too, so both steps can roll on these models
    models = rolling.build_models(coarse_cfg.with_(step=0.5e-3))
    models.cfg = coarse_cfg
    return models


@pytest.fixture(scope="session")
def coarse_result(coarse_models):
    return rolling.run_variants(coarse_models, rolling.VARIANTS)
