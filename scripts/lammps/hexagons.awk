# A LAMMPS data file (atom_style body rounded/polygon) of nx × ny regular rounded hexagons on a
# triangular lattice, every gap open (LAMMPS's fixed-size contact list aborts on deep initial
# overlaps); hexagons.in then compresses the periodic box until they touch.
# Variables: nx, ny (even), a (circumradius), rd (rounding diameter), gap (spacing / contact
# spacing), seed.
BEGIN {
    srand(seed)
    pi = atan2(0, -1)
    n = nx * ny
    d = (sqrt(3) * a + rd) * gap       # nearest-neighbour spacing, across flats
    dx = d * sqrt(3) / 2
    lx = nx * dx
    ly = ny * d
    mass = 1.5 * sqrt(3) * a * a       # density 1 per area
    izz = 5.0 / 12.0 * mass * a * a
    printf "LAMMPS twin of polydem polygons: %d rounded hexagons\n\n", n
    printf "%d atoms\n%d bodies\n1 atom types\n\n", n, n
    printf "0 %.10g xlo xhi\n0 %.10g ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms\n\n", lx, ly
    for (i = 0; i < nx; i++)
        for (j = 0; j < ny; j++) {
            k = i * ny + j + 1
            x[k] = (i + 0.5) * dx
            y[k] = (j + 0.25 + 0.5 * (i % 2)) * d
            printf "%d 1 1 %.10g %.10g %.10g 0\n", k, mass, x[k], y[k]
        }
    printf "\nBodies\n\n"
    for (k = 1; k <= n; k++) {
        printf "%d 1 %d\n6\n%.10g %.10g %.10g 0 0 0\n", k, 6 + 18 + 1, izz / 2, izz / 2, izz
        for (v = 0; v < 6; v++)
            printf "%.10g %.10g 0\n", a * cos(v * pi / 3), a * sin(v * pi / 3)
        printf "%.10g\n", rd
    }
    printf "\nVelocities\n\n"
    for (k = 1; k <= n; k++)
        printf "%d %.6g %.6g 0 0 0 0\n", k, 0.02 * (rand() - 0.5), 0.02 * (rand() - 0.5)
}
