"""Opening slipbench results files from the analysis scripts."""
import h5py


def open_results(path):
    """The results file at `path`, opened read-only; exits if it is not ours.

    Format 2 stores strings fixed-length, which h5py returns as bytes.
    """
    f = h5py.File(path, "r")
    if f.attrs.get("format") not in ("slipbench-results", b"slipbench-results"):
        f.close()
        raise SystemExit(f"{path}: not a slipbench results file")
    return f
