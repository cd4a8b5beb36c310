# Table 2.1, Lab1 parameters, exactly as printed: Y_rd != N_vd kept (M not symmetric), as the
# thesis' own simulator ran it. For a plant only (csad_model.load(..., plant=True)); a
# controller's or observer's model must be symmetric and refuses it.
base: lab1
name: lab1_asym
source: "Saeterdal 2018, Table 2.1, Lab1 parameters, added mass as printed (not symmetrised)"
symmetrize_added_mass: false
