"""The MuJoCo simulator: sites, field generation, scene, cameras, and the sim adapters of the
device ports."""
