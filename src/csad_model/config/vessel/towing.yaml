# CSAD towing-test set: Table 2.1, first column (the parameters of reference [21]).
# Correction: [21] prints the added-mass derivatives positive (3.26, 28.9, 0.525, 0.157, 14),
# which would be "removed mass" (Table 2.1 discussion). They are negated here, following the
# convention X_ud < 0 of eq. (2.6). Y_|v|v is printed +0.398 in that column and -0.398 in the
# next; we keep the printed +0.398 (it is a towing-test value) and loading warns if the damping
# goes negative in the operating envelope. x_g = 0 as printed.
name: towing
source: "Saeterdal 2018, Table 2.1, column [21], added-mass signs corrected"
m: 127.92
I_z: 62.0
x_g: 0.0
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
N_r: -0.0168
X_uu: 0.0
X_uuu: -8.56
Y_vv: 0.398
Y_vvv: -313.0
Y_rr: -3.450
Y_rrr: 0.0
N_vv: -0.209
N_vvv: 0.0
N_rr: -0.0115
N_rrr: -0.000358
Y_rv: -0.805
Y_vr: -0.845
N_rv: 0.08
N_vr: 0.08
munk: true
