-- The fabric of the thesis's contact vectors l^c (Eq. 2.16–2.17, Fig. 2.9a): from each
-- particle's centroid to its contact points, beside the contact normals' fabric of 0008. For
-- elongated grains the two stand across each other (Sec. 4.1, Fig. 4.19); the thesis's θ_F and
-- F₁₁ − F₂₂ of stretched grains are this tensor's. NULL for runs recorded before it.
ALTER TABLE samples ADD COLUMN fabric_l_xx REAL;
ALTER TABLE samples ADD COLUMN fabric_l_yy REAL;
ALTER TABLE samples ADD COLUMN fabric_l_xy REAL;
ALTER TABLE samples ADD COLUMN fabric_l_angle REAL;  -- degrees
