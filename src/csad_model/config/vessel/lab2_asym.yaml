# Appendix A.3 exactly as printed: the lab-2 set with M_A's Y_rd != N_vd kept (M not
# symmetric), as the thesis' own simulator ran it. For a plant only (csad_model.load(...,
# plant=True)); a controller's or observer's model must be symmetric and refuses it.
base: lab2
name: lab2_asym
source: "Saeterdal 2018, Appendix A.3, added mass as printed (not symmetrised)"
symmetrize_added_mass: false
