"""The fields of a PCD file as columns, for the scripts and benchmarks that read the tools'
clouds (labels.pcd, a truth cloud, a denoised or completed cloud) without PCL.

  from pcd_columns import PcdError, read_pcd_columns
  cols = read_pcd_columns("labels.pcd", ["label", "group"])   # {"label": [...], "group": [...]}

Binary and ascii data; of a field with several elements (COUNT > 1) the first. Binary values
come back as struct unpacks them (ints as int, floats as float), ascii ones as float.
"""
import struct

# PCD (TYPE, SIZE) -> struct code.
CODES = {("F", 4): "f", ("F", 8): "d", ("I", 4): "i", ("U", 4): "I", ("I", 2): "h",
         ("U", 2): "H", ("I", 1): "b", ("U", 1): "B", ("I", 8): "q", ("U", 8): "Q"}


class PcdError(RuntimeError):
    """A PCD file this reader cannot read; the message starts with the file's path."""


def read_pcd_columns(path, names=None):
    """The named fields of a PCD file (all of them when names is None) as a dict of lists.
    Raises PcdError on a truncated file or DATA other than binary or ascii, ValueError when
    a named field is missing."""
    with open(path, "rb") as f:
        header = {}
        while True:
            raw = f.readline()
            if not raw:
                raise PcdError("%s: truncated PCD header" % path)
            line = raw.decode("ascii", "replace").strip()
            if not line or line.startswith("#"):
                continue
            key, _, value = line.partition(" ")
            header[key] = value.split()
            if key == "DATA":
                break
        fields = header["FIELDS"]
        sizes = [int(x) for x in header["SIZE"]]
        types = header["TYPE"]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        n = int(header["POINTS"][0])
        offsets = [sum(counts[:i]) for i in range(len(fields))]
        names = list(dict.fromkeys(fields)) if names is None else names
        want = [(name, offsets[fields.index(name)]) for name in names]
        columns = {name: [] for name, _ in want}
        if header["DATA"][0] == "binary":
            fmt = "<" + "".join(CODES[(types[i], sizes[i])] * counts[i] for i in range(len(fields)))
            size = struct.calcsize(fmt)
            blob = f.read(n * size)
            if len(blob) < n * size:
                raise PcdError("%s: truncated PCD data" % path)
            for row in struct.iter_unpack(fmt, blob):
                for name, c in want:
                    columns[name].append(row[c])
        elif header["DATA"][0] == "ascii":
            for raw in f:
                vals = raw.split()
                if len(vals) < len(fields):
                    continue
                for name, c in want:
                    columns[name].append(float(vals[c]))
        else:
            raise PcdError("%s: PCD DATA %s is not supported by this script" % (path, header["DATA"][0]))
    return columns
