"""MPS operators (Koshizuka & Oka 1996), the PPE and its Jacobi-PCG solve."""
