"""mestereo.config.compose: the configs composed outside a Hydra app, and its argument checks."""

import pytest

from mestereo.config import compose


def test_a_string_of_overrides_is_a_type_error_that_says_a_list_is_expected():
    # Hydra would split the string into characters: "Error parsing override 'b'"
    with pytest.raises(TypeError, match=r"overrides must be a list of strings such as \['backend=sgbm'\], "
                                        r"got the string 'backend=sgbm'"):
        compose("backend=sgbm")
    # confusing it with hydra.compose(config_name, overrides): the message points to config_name
    with pytest.raises(TypeError, match="got the string 'train_app' .*config_name"):
        compose("train_app")
    assert compose(["backend=sgbm"]).backend._target_ == "mestereo.stereo.sgbm.SGBMStereo"
