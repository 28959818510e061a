"""One module per control law. Every law has the same signature:

    law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux)

p        packed gains (float64 vector, layout in the law's module)
t        time; q, v measured joint positions and velocities
qr, vr, ar   reference position, velocity, acceleration
rho      funnel radii rho_i(t)
s        the law's own state (may be empty); ds receives its time derivative
H0, b0   nominal inertia H0(q) and nominal C0(q, q') q' + G0(q), evaluated by the caller
nom_i, nom_f, ws   the nominal plant (for laws that need more of it, e.g. C0)
sv, sm   scratch: (8, n) vectors and an (n, n) matrix, free for the law
tau      receives the commanded torque tau_n
aux      receives the second block of the letter's performance vector z = [w1 x1; w2 aux]
         (xi for the backstepping laws, the velocity error x2 otherwise)
"""
