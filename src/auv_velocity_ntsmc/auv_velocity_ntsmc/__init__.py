"""Velocity control: NTSMC with an adaptive RBF-NN compensator, linear SMC and PD baselines;
the velocity controller node.
"""

from auv_velocity_ntsmc.limits import TauLimits, VelocityControlResult
from auv_velocity_ntsmc.ntsmc import NtsmcConfig, NtsmcController
from auv_velocity_ntsmc.pd_inner import PdConfig, VelocityPdController
from auv_velocity_ntsmc.prefilter import CommandPrefilter
from auv_velocity_ntsmc.rbf import kmeans_centres, RbfCompensator, RbfConfig
from auv_velocity_ntsmc.smc import SmcConfig, SmcController

__all__ = [
    'CommandPrefilter', 'TauLimits', 'VelocityControlResult', 'NtsmcConfig', 'NtsmcController',
    'PdConfig', 'VelocityPdController', 'RbfConfig', 'RbfCompensator', 'kmeans_centres',
    'SmcConfig', 'SmcController',
]
