"""Which characterization reads which runs: each procedure declares the data-sheet parameters its
data measures (`characterization:` in its header); every characterization gets all the runs that
declare its tag at once, since a figure like turn-on repeatability or a multi-profile thermal model
is a statement about several runs together."""

from collections.abc import Sequence

from compensation import scale_factor
from compensation.datasheet import Characterization, CharacterizedRun, Parameter

# tag -> characterization; each analysis module registers its own.
CHARACTERIZATIONS: dict[str, Characterization] = {}
CHARACTERIZATIONS[scale_factor.TAG] = scale_factor.characterize_scale_factor


def characterize(runs: Sequence[tuple[CharacterizedRun, Sequence[str]]]) -> list[Parameter]:
    """Every data-sheet parameter the runs measure: (run, its procedure's tags) pairs in, the
    parameters in the order of the tags' registration out."""
    parameters = []
    for tag, analysis in CHARACTERIZATIONS.items():
        tagged = [run for run, tags in runs if tag in tags]
        if tagged:
            parameters += analysis(tagged)
    return parameters
