import eirl


def test_version_is_exposed() -> None:
    assert eirl.__version__.count(".") == 2
    assert issubclass(eirl.EirlError, Exception)
