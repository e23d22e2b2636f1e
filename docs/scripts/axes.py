# per-axis final calibration errors (estimate - truth) and 1-sigma, from each run's calibration.csv;
# also checks the final error norms against the compare study's job files.
import csv, json, math, statistics as st
T = (0.01, 0.02, 0.02)
for m, g in [("circular-planar","local"),("constant-rate-accel","local"),("constant-rate-accel","global")]:
  for e in ("msckf","smoother"):
    R=[];S=[];P=[];TD=[];STD=[];mism=0.0
    for s in range(1,11):
      r=list(csv.DictReader(open(f"/tmp/res/axes/all/{m}-{g}-s{s}-{e}/calibration.csv")))[-1]
      q=[float(r[k]) for k in("q_x","q_y","q_z","q_w")]; sg=1 if q[3]>=0 else -1
      R.append([abs(math.degrees(2*sg*x)) for x in q[:3]])
      S.append([math.degrees(float(r[k])) for k in("sigma_theta_x","sigma_theta_y","sigma_theta_z")])
      P.append([abs(float(r[k])-t)*1e3 for k,t in zip(("p_x","p_y","p_z"),T)])
      TD.append(abs(float(r["t_d"])-0.04)*1e3); STD.append(float(r["sigma_t_d"])*1e3)
      job=json.load(open(f"/tmp/res/compare/jobs/{m}.{g}.{e}.s{s:04d}.json"))["outcome"]["Ok"]["final_error"]
      summ=json.load(open(f"/tmp/res/axes/all/{m}-{g}-s{s}-{e}/summary.json"))["final_calibration_error"]
      mism=max(mism,abs(job["rotation_deg"]-summ["rotation_deg"]))
    mean=lambda L,i: st.mean(x[i] for x in L)
    print(f"| {m} | {g} | {e} | " + " / ".join("%.3f"%mean(R,i) for i in range(3)) + " | " + " / ".join("%.3f"%mean(S,i) for i in range(3))
          + " | " + " / ".join("%.1f"%mean(P,i) for i in range(3)) + " | %.2f | %.2f | %.1e |" % (st.mean(TD), st.mean(STD), mism))
