"""Output writers: grid fields (XDMF + HDF5), history CSV, run metadata JSON."""

from spsim.io.fields import FieldWriter
from spsim.io.history import HistoryWriter
from spsim.io.runinfo import write_run_json

__all__ = ["FieldWriter", "HistoryWriter", "write_run_json"]
