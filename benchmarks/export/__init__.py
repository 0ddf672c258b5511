"""The exported controller: the C step's cost, high-order C exports, and the FMU in single
against double precision."""
