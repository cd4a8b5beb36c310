# CSAD lab-2 model with the cross terms set to zero as in Table 4.4 ("Updated for session 2").
# Otherwise identical to lab2 (Appendix A.3).
name: lab2_table44
source: "Appendix A.3 with the cross terms that Table 4.4 zeroes"
# Rigid body. Mass, inertia and x_g describe the ship's loading: override them for today's ship.
m: 127.92        # kg
I_z: 61.967      # kg m^2
x_g: 0.0375      # m (ERRATA: the text once says 0.00375)
# Added mass (negative by convention, Table 2.1 discussion)
X_ud: -10.0      # kg
Y_vd: -105.0     # kg
Y_rd: -0.525     # kg m
N_vd: -0.157     # kg m
N_rd: -3.4950    # kg m^2
# A.3's M_A has Y_rd != N_vd, so M = M_RB + M_A is not symmetric. We use the symmetric part
# (Y_rd and N_vd both replaced by their mean) so that M = M^T > 0 as Section 2.1 assumes.
symmetrize_added_mass: true
# Linear damping
X_u: -5.1
Y_v: -10.16
Y_r: -6.25
N_v: 0.0
N_r: -14.55
# Nonlinear damping
X_uu: 0.0
X_uuu: -18.6312
Y_vv: -0.8647
Y_vvv: -665.1745
Y_rr: -3.65
Y_rrr: 0.0
N_vv: -0.2388
N_vvv: 0.0
N_rr: -9.9597
N_rrr: -0.3101
# Cross terms (Table 4.4: zero)
Y_rv: 0.0
Y_vr: 0.0
N_rv: 0.0
N_vr: 0.0
# Munk terms (eqs. 2.20-2.22 as corrected in ERRATA) are derived from the added mass:
#   Yur = -X_ud, Nuv = -(Y_vd - X_ud), Nur = -Y_rd
munk: true
