"""Every kind of bad input the scenarios refuse, shared by the test and the docs table
(tools/bad_input_table.py writes docs/bad_inputs.md from it). Each case: a description, the
arguments after `warpsph scenario NAME`, an optional TOML scenario file's text, and a fragment
the one-line message must contain. SCENARIO_CASES lists them by scenario."""

CASES = [
    ("negative particle count", ["--particles", "-5"], None, "--particles must be an integer in [11, 20001] (got -5)"),
    ("non-numeric particle count", ["--particles", "abc"], None, "must be an integer (got 'abc')"),
    ("too few particles", ["--particles", "5"], None, "--particles must be an integer in [11, 20001] (got 5)"),
    ("too many particles", ["--particles", "30000"], None, "--particles must be an integer in [11, 20001]"),
    ("one layer", ["--layers", "1"], None, "--layers must be an integer in [2, 401] (got 1)"),
    ("fractional layers", ["--layers", "2.5"], None, "--layers: must be an integer (got '2.5')"),
    ("negative velocity", ["--velocity", "-1"], None, "--velocity must be a finite number in [0, c = 6758.5) m/s (got -1.0)"),
    ("non-finite velocity", ["--velocity", "nan"], None, "--velocity: must be finite (got 'nan')"),
    ("velocity at or above the wave speed", ["--velocity", "7000"], None, "--velocity must be a finite number in [0, c"),
    ("zero end time", ["--end-time", "0"], None, "--end-time must be a finite number > 0 (got 0.0)"),
    ("negative end time in exponent form", ["--end-time", "-1e-6"], None, "--end-time must be a finite number > 0 (got -1e-06)"),
    ("end time beyond a million steps", ["--end-time", "1"], None, "at most 1000000 time steps"),
    ("no frames", ["--frames", "0"], None, "--frames must be an integer in [1, 10000] (got 0)"),
    ("more frames than steps", ["--frames", "5000"], None, "--frames must be an integer in [1, 567]"),
    ("support below 1.2 dx (no neighbours to speak of)", ["--h", "0.0001"], None, "--h must be >= "),
    ("support swallowing the bar in driven layers", ["--h", "1.0"], None, "driven layers at each end leave free"),
    ("infinite h", ["--h", "inf"], None, "--h: must be finite (got 'inf')"),
    ("unknown support convention", ["--kernel-support", "3h"], None, "invalid choice: '3h'"),
    ("unknown damage model", ["--damage-model", "3"], None, "invalid choice: '3'"),
    ("Courant number above 1", ["--courant", "2"], None, "--courant must be in (0, 1] (got 2.0)"),
    ("negative viscosity", ["--viscosity", "-0.1"], None, "--viscosity must be in [0, 10] (got -0.1)"),
    ("hourglass strength out of range", ["--hourglass", "500"], None, "--hourglass must be in [0, 100] (got 500.0)"),
    ("XSPH coefficient above 1", ["--xsph", "2"], None, "--xsph must be in [0, 1] (got 2.0)"),
    ("unknown momentum form", ["--momentum-form", "sph"], None, "invalid choice: 'sph'"),
    ("unknown non-local average", ["--nonlocal", "stress"], None, "--nonlocal: invalid choice: 'stress'"),
    ("profile time after the end time", ["--profile-at", "1e-3"], None, "--profile-at must be a time in (0, 2.21943e-05] s"),
    ("negative profile time", ["--profile-at", "-1e-6"], None, "--profile-at must be a time in (0, 2.21943e-05] s (the end time) (got -1e-06)"),
    ("non-local average as a TOML number", ["--config", "{config}"], "nonlocal = 1\n", "config key 'nonlocal' must be one of strain, energy, none (got 1)"),
    ("unknown formulation", ["--formulation", "eulerian"], None, "invalid choice: 'eulerian'"),
    ("total-Lagrangian with an updated-Lagrangian momentum form", ["--formulation", "tlsph", "--momentum-form",
     "difference"], None, "--momentum-form must be 'variational' with --formulation tlsph"),
    ("non-positive Young's modulus", ["--youngs-modulus", "0"], None, "--youngs-modulus must be a finite number > 0 (got 0.0)"),
    ("negative density", ["--density", "-3"], None, "--density must be a finite number > 0 (got -3.0)"),
    ("Poisson's ratio of 0.5", ["--poisson-ratio", "0.5"], None, "--poisson-ratio must be in (-1, 0.5) (got 0.5)"),
    ("eps_tu not above eps_t0", ["--critical-failure-strain", "0.01"], None,
     "--critical-failure-strain must be > initial_failure_strain = 0.022 (got 0.01)"),
    ("unknown device", ["--device", "tpu"], None, "--device must be one of"),
    ("negative checkpoint interval", ["--checkpoint-every", "-1"], None, "--checkpoint-every: must be >= 0 (got '-1')"),
    ("empty output path", ["--out", ""], None, "--out: must name a directory (got an empty path)"),
    ("output path under a regular file", ["--out", "{file}/run"], None, "cannot be written"),
    ("output directory holding another run", ["--out", "{run}"], None, "already holds a run (run.json)"),
    ("unknown flag", ["--partcles", "151"], None, "unrecognized arguments: --partcles 151"),
    ("config file missing", ["--config", "{tmp}/missing.toml"], None, "cannot be read (No such file or directory)"),
    ("config file not TOML", ["--config", "{config}"], "particles = \n", "is not valid TOML"),
    ("config key unknown", ["--config", "{config}"], "partcles = 151\n", "config key 'partcles' is unknown"),
    ("config value of the wrong type", ["--config", "{config}"], 'particles = "many"\n',
     "config key 'particles' must be a number (got 'many')"),
    ("config value out of range", ["--config", "{config}"], "velocity = -3\n", "config key 'velocity' must be a finite number in [0, c = 6758.5) m/s (got -3.0)"),
    ("config choice unknown", ["--config", "{config}"], 'damage-model = "3"\n',
     "config key 'damage-model' must be one of 1, 2, none (got '3')"),
    ("config switch not a boolean", ["--config", "{config}"], "quiet = 1\n",
     "config key 'quiet' must be true or false (got 1)"),
    ("config value valid, command line invalid (the flag wins, and is checked)", ["--config", "{config}",
     "--particles", "3"], "particles = 151\n", "--particles must be an integer in [11, 20001] (got 3)"),
]


SPECIMEN_CASES = [
    ("pore larger than the box", ["--generate", "cavity", "--edge-voxels", "16", "--radius-voxels", "9"], None,
     "--radius-voxels must be in [2, 5] voxels: at least 2 spacings, and clear of the grips (L/2 - 3 dx) (got 9.0)"),
    ("pore radius in metres beyond the box", ["--generate", "cavity", "--radius", "2e-5"], None,
     "--radius must be in [2e-06, 9e-06] m"),
    ("radius under two spacings", ["--generate", "cavity", "--radius", "1.5e-6"], None,
     "--radius must be in [2e-06, 9e-06] m: at least 2 spacings, and clear of the grips (L/2 - 3 dx) (got 1.5e-06)"),
    ("radius with a plain box", ["--generate", "box", "--radius-voxels", "3"], None,
     "--radius-voxels must be left out with --generate box"),
    ("edge not a whole number of voxels", ["--edge", "2.45e-5"], None,
     "--edge must be a whole number of voxels of dx = 1e-06 m (24.5 voxels)"),
    ("edge in metres and in voxels", ["--edge", "2.4e-5", "--edge-voxels", "24"], None,
     "--edge-voxels must be left out when --edge is given"),
    ("box too small", ["--edge-voxels", "3"], None, "--edge-voxels must be 6 to 400 voxels"),
    ("unknown material key", ["--config", "{config}"], "[materials.matrix]\nyoungs-modulos = 5e9\n",
     "config key 'youngs-modulos' in [materials.matrix] is unknown (allowed: critical-failure-strain"),
    ("unknown material", ["--config", "{config}"], "[materials.quartz]\nyoungs-modulus = 94.5e9\n",
     "config table [materials.quartz] is unknown (allowed: [materials.inclusion], [materials.matrix])"),
    ("missing material", ["--generate", "inclusion"], None,
     "--generate must be 'box' or 'cavity' unless the inclusion's material is given"),
    ("incomplete material", ["--config", "{config}"], 'generate = "inclusion"\n[materials.inclusion]\ndensity = 2650\n',
     "material [materials.inclusion] is incomplete: it needs youngs-modulus, poisson-ratio (given: density)"),
    ("Poisson's ratio of 0.5", ["--matrix-poisson-ratio", "0.5"], None,
     "--matrix-poisson-ratio must be in (-1, 0.5) (got 0.5)"),
    ("Poisson's ratio below -1 in a material table", ["--config", "{config}"],
     "[materials.matrix]\npoisson-ratio = -1.5\n", "config key 'materials.matrix.poisson-ratio' must be in (-1, 0.5)"),
    ("non-positive Young's modulus", ["--matrix-youngs-modulus", "0"], None,
     "--matrix-youngs-modulus must be a finite number > 0 (got 0.0)"),
    ("negative inclusion modulus", ["--generate", "inclusion", "--inclusion-youngs-modulus", "-9e10",
                                    "--inclusion-poisson-ratio", "0.07", "--inclusion-density", "2650"], None,
     "--inclusion-youngs-modulus must be a finite number > 0 (got -90000000000.0)"),
    ("unknown generator", ["--generate", "sphere"], None, "--generate: invalid choice: 'sphere'"),
    ("remote stress with grips", ["--remote-stress", "1e5"], None,
     "--remote-stress must be left out unless --boundary exact (got 100000.0)"),
    ("zero remote stress", ["--boundary", "exact", "--remote-stress", "0"], None,
     "--remote-stress must be a finite, non-zero stress"),
    ("relaxation tolerance of 1", ["--relax", "--relax-tolerance", "1"], None,
     "--relax-tolerance must be in (0, 1) (got 1.0)"),
    ("negative relaxation force tolerance", ["--relax", "--relax-force-tolerance", "-1e-3"], None,
     "--relax-force-tolerance must be in (0, 1) (got -0.001)"),
    ("unknown boundary", ["--boundary", "clamped"], None, "--boundary: invalid choice: 'clamped'"),
    ("2D image", ["--image", "{tmp}/image2d.npy"], None, "--image must be a 3D image (z, y, x)"),
    ("float image", ["--image", "{tmp}/float.npy"], None, "integer labels"),
    ("image label with no material", ["--image", "{tmp}/label7.npy"], None, "the image has label 7"),
    ("material with no label", ["--image", "{tmp}/labels.npy", "--phases", "{config}"],
     '[phases]\n1 = "clay"\n[materials.clay]\nyoungs-modulus = 5e9\npoisson-ratio = 0.3\ndensity = 2350\n'
     '[materials.quartz]\nkind = "rigid"\ndensity = 2650\n', "a material with no label is likely a typo"),
    ("raw file whose size does not match its shape", ["--image", "{tmp}/labels.raw", "--image-shape", "4", "5", "5",
                                                     "--image-dtype", "uint8"], None,
     "filling the 343 bytes of labels.raw with uint8 (this shape makes 100 bytes)"),
    ("voxel size of zero", ["--image", "{tmp}/labels.npy", "--voxel-size", "0"], None,
     "--voxel-size must be a finite number > 0 (got 0.0)"),
    ("image with no solid voxel", ["--image", "{tmp}/void.npy"], None, "voxels other than the void label 0"),
    ("image too large for the device", ["--image", "{tmp}/huge.raw", "--image-shape", "2000", "2000", "2000",
                                        "--image-dtype", "uint8"], None, "--image must be a specimen that fits the device"),
    ("image with a cavity", ["--image", "{tmp}/labels.npy", "--generate", "cavity"], None,
     "--generate must be 'box' (the default) or left out with --image"),
]

SCENARIO_CASES = {"bar": CASES, "specimen": SPECIMEN_CASES}


def prepare(tmp, args, config_text):
    """Lay out a case's scratch directory (a regular file, a directory holding a run, the
    scenario file) and return its full argument list after `warpsph scenario bar`."""
    import json
    from pathlib import Path

    tmp = Path(tmp)
    (tmp / "file").write_text("not a directory")
    (tmp / "existing-run").mkdir()
    (tmp / "existing-run" / "run.json").write_text(json.dumps({"status": "completed"}))
    config = tmp / "case.toml"
    if config_text is not None:
        config.write_text(config_text)
    if any("{tmp}/" in a for a in args):
        write_images(tmp)
    fill = {"file": str(tmp / "file"), "run": str(tmp / "existing-run"), "tmp": str(tmp), "config": str(config)}
    argv = [a.format(**fill) for a in args]
    if "--out" not in argv:
        argv += ["--out", str(tmp / "out")]
    if "--device" not in argv:
        argv += ["--device", "cpu"]
    return argv


def write_images(tmp) -> None:
    """The label images the specimen's cases read: a valid 7^3 clay block with a quartz grain (as
    .npy and .raw), a 2D one, a float one, one with an unmapped label, an all-void one and a
    2000^3 .raw that exists only as a sparse file (nothing of it is read)."""
    import numpy as np

    labels = np.ones((7, 7, 7), np.uint8)
    labels[2:5, 2:5, 2:5] = 2
    np.save(tmp / "labels.npy", labels)
    labels.tofile(tmp / "labels.raw")
    np.save(tmp / "image2d.npy", labels[0])
    np.save(tmp / "float.npy", labels.astype(np.float32))
    unmapped = labels.copy()
    unmapped[0, 0, 0] = 7
    np.save(tmp / "label7.npy", unmapped)
    np.save(tmp / "void.npy", np.zeros_like(labels))
    with open(tmp / "huge.raw", "wb") as f:
        f.truncate(2000**3)
