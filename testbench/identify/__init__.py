"""Identification of the TS model (`testbench identify`): `settings`, excitation `dataset`, ANFIS training
(`learn`) and accuracy `scoring`."""
from testbench.identify.dataset import Dataset, generate_dataset
from testbench.identify.learn import identify
from testbench.identify.settings import IdentifySettings

__all__ = ["Dataset", "IdentifySettings", "generate_dataset", "identify"]
