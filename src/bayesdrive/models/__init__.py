from bayesdrive.models.module import SteeringModule
from bayesdrive.models.steering_net import SteeringNet

__all__ = ["SteeringModule", "SteeringNet"]
