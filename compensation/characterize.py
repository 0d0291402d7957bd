"""Which characterization reads which runs: each procedure declares the data-sheet parameters its
data measures (`characterization:` in its header); every characterization gets all the runs that
declare its tag at once, since a figure like turn-on repeatability or a multi-profile thermal model
is a statement about several runs together."""

from collections.abc import Sequence

from compensation.bias_temperature import bias_temperature
from compensation.datasheet import Characterization, CharacterizationError, CharacterizedRun, Parameter
from compensation.noise_datasheet import characterize_noise
from compensation.repeatability import repeatability
from compensation.scale_factor import characterize_scale_factor
from compensation.thermal_model import characterize_thermal_model
from compensation.warmup import warmup

# tag -> characterization, in the data sheet's order; each analysis module registers its own.
CHARACTERIZATIONS: dict[str, Characterization] = {}
CHARACTERIZATIONS["scale_factor"] = characterize_scale_factor
CHARACTERIZATIONS["noise"] = characterize_noise
CHARACTERIZATIONS["bias_temperature"] = bias_temperature
CHARACTERIZATIONS["warmup"] = warmup
CHARACTERIZATIONS["repeatability"] = repeatability
CHARACTERIZATIONS["thermal_model"] = characterize_thermal_model


def characterize_each(runs: Sequence[tuple[CharacterizedRun, Sequence[str]]]) -> tuple[list[Parameter], list[str]]:
    """Every data-sheet parameter the runs measure: (run, its procedure's tags) pairs in, the
    parameters in the order of the tags' registration out, and one note per characterization that
    could not give its parameters (the others still do)."""
    parameters, notes = [], []
    for tag, analysis in CHARACTERIZATIONS.items():
        tagged = [run for run, tags in runs if tag in tags]
        if not tagged:
            continue
        try:
            parameters += analysis(tagged)
        except CharacterizationError as e:
            notes.append(f"{tag}: {e}")
    return parameters, notes
