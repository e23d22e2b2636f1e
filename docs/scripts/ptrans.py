# mean |final p_CI error| per axis (mm) over seeds, from the studies' job files
import json, glob, statistics as st
for study in ("paper-sim","compare"):
  keys=sorted({tuple(f.split("/")[-1].split(".")[:3]) for f in glob.glob(f"/tmp/res/{study}/jobs/*.json")})
  for m,g,e in keys:
    if m not in ("one-axis-rotation","pure-translation","circular-planar","constant-rate-accel","straight-line"): continue
    L=[json.load(open(f))["outcome"]["Ok"]["final_error"]["translation_m"] for f in glob.glob(f"/tmp/res/{study}/jobs/{m}.{g}.{e}.s*.json")]
    print(study,m,g,e,len(L)," / ".join("%.1f"%(1e3*st.mean(abs(x[i]) for x in L)) for i in range(3)))
