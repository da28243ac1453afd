"""Integer tags of the meshed scene (cells and facets), shared by the mesher and the physics."""

ELASTOMER = 1
#: LM cells carry LM_BASE + cluster index (one tag per connected liquid-metal volume).
LM_BASE = 100

LEFT_LM = 11       # x = 0, liquid-metal part (electrode, grip)
LEFT_EL = 12       # x = 0, elastomer part (grip)
RIGHT_LM = 21      # x = L, liquid-metal part
RIGHT_EL = 22      # x = L, elastomer part
SYM_Y = 31         # mirror plane y = 0 (u_y = 0)
SYM_Z = 32         # mirror plane z = 0 (u_z = 0)
INTERFACE = 40     # liquid metal / elastomer
OUTER = 50         # traction-free lateral faces

LEFT = (LEFT_LM, LEFT_EL)
RIGHT = (RIGHT_LM, RIGHT_EL)
