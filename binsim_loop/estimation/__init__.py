"""Estimating the source position: beliefs as objects over the square-root UKF and its mixture.

- `ukf`: the square-root UKF as pure functions (eqs. (1)-(4));
- `gmukf`: its Gaussian mixture, front/back hypotheses kept apart;
- `beliefs`: the belief objects the loop runs (`SquareRootUKF`, `GaussianMixtureUKF`,
  `ListenPrior`), each ``predict``, ``update``, ``gaussian``;
- `exact`: beliefs that keep all the information (`GridBelief`, `ParticleBelief`), the same
  protocol;
- `association`, `bank`: several sources, a belief per source associated by JIPDA
  (`SourceBank`, itself a belief object).
"""

from binsim_loop.estimation.association import DetectionModel
from binsim_loop.estimation.bank import BankSettings, SourceBank
from binsim_loop.estimation.beliefs import (
    FilterSettings,
    GaussianMixtureUKF,
    ItdMeasurement,
    ListenPrior,
    SquareRootUKF,
)
from binsim_loop.estimation.exact import (
    GridBelief,
    GridSettings,
    ParticleBelief,
    ParticleSettings,
)
from binsim_loop.estimation.gmukf import Mixture, MixtureSettings
from binsim_loop.estimation.ukf import UnscentedParams

__all__ = [
    "BankSettings",
    "DetectionModel",
    "FilterSettings",
    "GaussianMixtureUKF",
    "GridBelief",
    "GridSettings",
    "ItdMeasurement",
    "ListenPrior",
    "Mixture",
    "MixtureSettings",
    "ParticleBelief",
    "ParticleSettings",
    "SourceBank",
    "SquareRootUKF",
    "UnscentedParams",
]
