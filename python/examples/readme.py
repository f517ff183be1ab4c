import numpy as np, pmsmc

spec = pmsmc.load("examples/pm270l8/pmsmc.toml")     # pmsmc.SpecError (file, line, key) on bad input
print(spec.check()["table_bytes"], "bytes of tables")  # the check report, as a dict
spec.compile("c", out="out/c")                         # pm270.h, pm270.c; or "rust", "hls"
prog = spec.program()                                  # the exact interpreter: the C's bits
t = np.arange(200) * 50e-6                             # 10 ms of 50 us samples at 1000 rpm
out = prog.run({"id": 0.0, "iq": 0.0, "theta": 419 * t, "omega": 419.0, "torque_ref": 150.0})
print(out["iq_ref"][:4], out["vq"][:4])                # numpy arrays, A and V
print(spec.simulate("ripple")["table"])                # closed loops on the independent plant
