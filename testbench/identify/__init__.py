"""Identification of the TS model (`testbench identify`): `settings`, excitation `dataset`, ANFIS training
(`learn`), accuracy `scoring`, and the complete model with the MPC's terminal ingredients (`model`)."""
from testbench.identify.dataset import Dataset, generate_dataset
from testbench.identify.learn import identify
from testbench.identify.model import identify_model
from testbench.identify.settings import IdentifySettings

__all__ = ["Dataset", "IdentifySettings", "generate_dataset", "identify", "identify_model"]
