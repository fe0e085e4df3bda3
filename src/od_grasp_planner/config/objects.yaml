# Object catalogue: the six objects of Zhao et al. 2021 (sizes from the authors' simulation).
# Units: metres, kilograms. Object frame: centre of the primitive; a cylinder's axis is z,
# a box's edges are along x, y, z with full edge lengths in `size`.
# Adding a primitive object is one entry here.
objects:
  - {name: wangwang,  id: 1, shape: cylinder, radius: 0.032, height: 0.090, mass: 0.1, friction: 1.0}
  - {name: weiquan,   id: 2, shape: cylinder, radius: 0.023, height: 0.135, mass: 0.1, friction: 1.0}
  - {name: binggan,   id: 3, shape: cylinder, radius: 0.035, height: 0.165, mass: 0.1, friction: 1.0}
  - {name: leshi,     id: 4, shape: cylinder, radius: 0.033, height: 0.206, mass: 0.1, friction: 1.0}
  - {name: mofang,    id: 5, shape: box, size: [0.06, 0.06, 0.06], mass: 0.1, friction: 1.0}
  - {name: dingshuji, id: 6, shape: box, size: [0.06, 0.14, 0.06], mass: 0.1, friction: 1.0}
