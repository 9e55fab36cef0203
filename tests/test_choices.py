"""torchrl_mbae.choices: one place for every option's allowed values, read by the components and by the schema."""
import subprocess
import sys

import pytest

from torchrl_mbae import choices
from torchrl_mbae.modules import MBAEExploration, TemperatureSchedule
from torchrl_mbae.objectives import CACLALoss
from torchrl_mbae.pipeline.builders import LEARNERS
from torchrl_mbae.pipeline.builders.common import ACTIVATIONS


def test_the_components_take_the_choices_from_there():
    assert CACLALoss.WEIGHTINGS is choices.CACLA_WEIGHTINGS
    assert CACLALoss.LOSS_FUNCTIONS is choices.LOSS_FUNCTIONS
    assert MBAEExploration.NORMALIZATIONS is choices.NORMALIZATIONS
    assert MBAEExploration.START_FROM is choices.START_FROM
    assert MBAEExploration.SCHEDULES is choices.MBAE_SCHEDULES


def test_the_mappings_name_every_choice_and_no_other():
    assert tuple(LEARNERS) == choices.LEARNERS
    assert tuple(ACTIVATIONS) == choices.ACTIVATIONS


def test_a_component_refuses_a_value_outside_the_choices():
    with pytest.raises(ValueError, match=r"^kind='cosine': expected one of log, inverse_log$"):
        TemperatureSchedule("cosine")


def test_the_choices_import_nothing():
    code = "import sys; before = set(sys.modules); import torchrl_mbae.choices; print(sorted(set(sys.modules) - before))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "['torchrl_mbae', 'torchrl_mbae.choices']"
