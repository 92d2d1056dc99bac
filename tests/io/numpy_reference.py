"""numpy side of the .npy/.npz/pickle interoperability tests (tests/io/*_test.cpp).

  numpy_reference.py write DIR   writes files with numpy's own writers into DIR
  numpy_reference.py check DIR   loads every ours_* file sculptor wrote into DIR and checks it

Exit status 0 when every check passes; messages on stderr otherwise.
"""
import os
import pickle
import sys

import numpy as np

DTYPES = ["bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
          "float32", "float64"]


def ref(dtype, shape=(2, 3, 4)):
    """Same values as reference_array() in npy_test_support.hpp."""
    n = int(np.prod(shape))
    i = np.arange(n, dtype=np.uint64)
    if dtype == "bool":
        v = i % 3 == 0
    elif dtype.startswith("float"):
        v = (i.astype(np.float64) * 0.25 - 3.0).astype(dtype)
    else:
        v = (i * np.uint64(2654435761)).astype(dtype)
    return v.reshape(shape)


def reference_dict():
    shared = ref("float64", (2, 2))
    return {
        "v_template": ref("float64", (5, 3)),
        "faces": ref("uint32", (4, 3)),
        "fortran": np.asfortranarray(ref("float32")),
        "big_endian": ref("float64").astype(">f8"),
        "big_endian_fortran": np.asfortranarray(ref("int32").astype(">i4")),
        "flags": ref("bool"),
        "empty": np.zeros((0, 3)),
        "scalar_f8": np.float64(3.5),
        "scalar_i4": np.int32(-7),
        "n": 7,
        "big": 2 ** 40,
        "neg": -3,
        "ratio": 0.125,
        "name": "h\u00e9llo",
        "flag": True,
        "nothing": None,
        "raw": b"\x00\x01\xff",
        "nested": {"list": [1, "two", (3.0, None)], "empty": []},
        "shared_a": shared,
        "shared_b": shared,
    }


def write_object_npy(path, obj, protocol):
    """np.save(allow_pickle=True) always uses protocol 3; this writes the same file with any."""
    holder = np.empty((), dtype=object)
    holder[()] = obj
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, np.lib.format.header_data_from_array_1_0(holder))
        pickle.dump(holder, f, protocol=protocol)


def write(folder):
    for dt in DTYPES:
        np.save(os.path.join(folder, f"np_{dt}.npy"), ref(dt))
    np.save(os.path.join(folder, "np_be_f8.npy"), ref("float64").astype(">f8"))
    np.save(os.path.join(folder, "np_be_i4.npy"), ref("int32").astype(">i4"))
    np.save(os.path.join(folder, "np_be_u2.npy"), ref("uint16").astype(">u2"))
    np.save(os.path.join(folder, "np_fortran_f8.npy"), np.asfortranarray(ref("float64")))
    np.save(os.path.join(folder, "np_fortran_be_i4.npy"),
            np.asfortranarray(ref("int32").astype(">i4")))
    for version in [(1, 0), (2, 0), (3, 0)]:
        with open(os.path.join(folder, f"np_v{version[0]}.npy"), "wb") as f:
            np.lib.format.write_array(f, ref("float32"), version=version)
    np.save(os.path.join(folder, "np_scalar.npy"), np.float64(2.5))
    np.save(os.path.join(folder, "np_empty.npy"), np.zeros((0, 3), dtype="<i2"))

    members = {dt: ref(dt) for dt in DTYPES}
    members["be_f8"] = ref("float64").astype(">f8")
    members["fortran_f8"] = np.asfortranarray(ref("float64"))
    np.savez(os.path.join(folder, "np_savez.npz"), **members)
    np.savez_compressed(os.path.join(folder, "np_savez_compressed.npz"), **members)

    d = reference_dict()
    np.save(os.path.join(folder, "dict_default.npy"), d, allow_pickle=True)
    for protocol in (2, 3, 4, 5):
        write_object_npy(os.path.join(folder, f"dict_p{protocol}.npy"), d, protocol)
        with open(os.path.join(folder, f"dict_p{protocol}.pkl"), "wb") as f:
            pickle.dump(d, f, protocol=protocol)


def check(folder):
    """Checks every ours_* file in folder: ours_<dtype>.npy, ours_scalar.npy, ours_empty.npy
    and ours_*.npz archives holding one ref(dtype) member per dtype."""
    failures = []

    def expect(cond, what):
        if not cond:
            failures.append(what)

    def same(path, a, expected):
        expect(a.dtype == expected.dtype, f"{path}: dtype {a.dtype}, expected {expected.dtype}")
        expect(a.shape == expected.shape, f"{path}: shape {a.shape}, expected {expected.shape}")
        expect(a.tobytes() == expected.tobytes(), f"{path}: values differ")

    names = sorted(n for n in os.listdir(folder) if n.startswith("ours_"))
    expect(names, f"{folder}: no ours_* files to check")
    for name in names:
        path = os.path.join(folder, name)
        stem = name[len("ours_"):].rsplit(".", 1)[0]
        if name.endswith(".npz"):
            with np.load(path) as z:
                expect(sorted(z.files) == sorted(DTYPES), f"{path}: keys {sorted(z.files)}")
                for dt in set(DTYPES) & set(z.files):
                    same(f"{path}: member {dt}", z[dt], ref(dt))
            continue
        a = np.load(path, allow_pickle=False)
        if stem in DTYPES:
            same(path, a, ref(stem))
        elif stem == "scalar":
            same(path, a, np.array(-3.0))
        elif stem == "empty":
            same(path, a, np.zeros((0, 3), dtype="<i2"))
        else:
            expect(False, f"{path}: unknown file")
        raw = open(path, "rb").read()
        header_len = int.from_bytes(raw[8:10], "little")
        expect(raw[6] == 1 and (10 + header_len) % 64 == 0,
               f"{path}: version {raw[6]}, data at byte {10 + header_len}, expected 1.0 and a "
               "multiple of 64")
    for failure in failures:
        print("numpy_reference.py check:", failure, file=sys.stderr)
    print(f"numpy_reference.py check: {len(names)} files, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("write", "check"):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    if sys.argv[1] == "write":
        write(sys.argv[2])
        sys.exit(0)
    sys.exit(check(sys.argv[2]))
