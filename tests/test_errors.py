"""Expected errors are one line naming the file, and cross process boundaries."""


def test_data_error_names_file_and_survives_pickling():
    import pickle

    from gazeattn.errors import DataError

    err = pickle.loads(pickle.dumps(DataError("a/b.h5", "targets: expected 28 columns, got 3")))
    assert str(err) == "a/b.h5: targets: expected 28 columns, got 3" and err.path == "a/b.h5"
