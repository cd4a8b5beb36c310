# CSAD lab-1 model: Table 2.1, column "Lab1 parameters" (used in lab session 1, March 2018).
name: lab1
source: "Saeterdal 2018, Table 2.1, Lab1 parameters"
m: 127.92
I_z: 61.967      # Table 2.1 rounds to 62; the text gives 61.987 and A.3 61.967: we keep A.3's
x_g: 0.0375
X_ud: -3.26
Y_vd: -28.9
Y_rd: -0.525
N_vd: -0.157
N_rd: -14.0
symmetrize_added_mass: true
X_u: -2.33
Y_v: -4.67
Y_r: -7.25
N_v: 0.0
N_r: -6.916
X_uu: 0.0
X_uuu: -8.56
Y_vv: -0.398
Y_vvv: -313.0
Y_rr: -3.450
Y_rrr: 0.0
N_vv: -0.209
N_vvv: 0.0
N_rr: -4.734
N_rrr: -0.147
Y_rv: -0.805
Y_vr: -0.845
N_rv: 0.08
N_vr: 0.08
munk: true
