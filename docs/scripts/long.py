# constant-rate-accel with global pose, 120 s: final errors and 1-sigma, from calibration.csv and summary.json
import csv, json, math
for s in (1,2,3):
  for e in ("msckf","smoother"):
    d=f"/tmp/res/axes/long/cra-global-120-s{s}-{e}"
    rows=list(csv.DictReader(open(d+"/calibration.csv")))
    sm=json.load(open(d+"/summary.json"))
    def at(t):
      r=min(rows,key=lambda r:abs(int(r["timestamp_ns"])*1e-9-t))
      return (float(r["t_d"])-0.04)*1e3, float(r["sigma_t_d"])*1e3
    out=" | ".join("%.2f (%.2f)"%at(t) for t in (20,60,120))
    q=[float(rows[-1][k]) for k in("q_x","q_y","q_z","q_w")]; sg=1 if q[3]>=0 else -1
    ax=" / ".join("%.3f"%abs(math.degrees(2*sg*x)) for x in q[:3])
    print(f"| {s} | {e} | {out} | {ax} | {sm['nees']['time_offset']:.1f} |")
