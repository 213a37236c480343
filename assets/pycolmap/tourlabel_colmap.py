"""tourlabel's driver for pycolmap: one COLMAP stage per call, the same database and sparse/N
models the colmap binary makes. Progress is COLMAP's own log (stderr) plus lines
"tourlabel-progress STAGE DONE TOTAL" on stdout. Written by tourlabel; run by tourlabel."""

import argparse
import os
import sys


def device(gpu):
    import pycolmap

    return pycolmap.Device.cuda if gpu else pycolmap.Device.cpu


def extract(args):
    import pycolmap

    options = pycolmap.FeatureExtractionOptions()
    options.max_image_size = args.max_image_size
    options.sift.max_num_features = args.max_num_features
    options.sift.first_octave = args.first_octave
    options.num_threads = args.threads
    options.use_gpu = args.gpu
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = args.camera_model
    pycolmap.extract_features(
        args.database,
        args.images,
        camera_mode=pycolmap.CameraMode.SINGLE,
        reader_options=reader,
        extraction_options=options,
        device=device(args.gpu),
    )


def match(args):
    import pycolmap

    options = pycolmap.FeatureMatchingOptions()
    options.num_threads = args.threads
    options.use_gpu = args.gpu
    if args.matcher == "exhaustive":
        pycolmap.match_exhaustive(args.database, matching_options=options, device=device(args.gpu))
    else:
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = args.overlap
        pairing.quadratic_overlap = args.quadratic
        pycolmap.match_sequential(
            args.database, matching_options=options, pairing_options=pairing, device=device(args.gpu)
        )


def map_images(args):
    import pycolmap

    os.makedirs(args.output, exist_ok=True)
    if args.mapper == "global":
        options = pycolmap.GlobalPipelineOptions()
        options.num_threads = args.threads
        if args.seed >= 0:
            options.random_seed = args.seed
            options.mapper.random_seed = args.seed
        models = pycolmap.global_mapping(args.database, args.images, args.output, options)
    else:
        options = pycolmap.IncrementalPipelineOptions()
        options.num_threads = args.threads
        if args.init_image_id >= 0:
            options.init_image_id1 = args.init_image_id
        registered = [0]

        def next_image():
            registered[0] += 1
            print(f"tourlabel-progress mapping {registered[0]} {args.total}", flush=True)

        models = pycolmap.incremental_mapping(
            args.database, args.images, args.output, options, next_image_callback=next_image
        )
    # Both mappers write sparse/N themselves; write again so every returned model is on disk.
    for index, model in models.items():
        path = os.path.join(args.output, str(index))
        os.makedirs(path, exist_ok=True)
        model.write(path)
        print(
            f"tourlabel-model {index} {model.num_reg_images()} {model.num_points3D()}",
            flush=True,
        )


def triangulate(args):
    import pycolmap

    # The start model's image and camera ids are the database's (tourlabel wrote it so).
    start = pycolmap.Reconstruction(args.input)
    os.makedirs(args.output, exist_ok=True)
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = args.threads
    model = pycolmap.triangulate_points(
        start, args.database, args.images, args.output, clear_points=True, options=options
    )
    model.write(args.output)
    print(f"tourlabel-model 0 {model.num_reg_images()} {model.num_points3D()}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest="stage", required=True)
    sub.add_parser("version")
    e = sub.add_parser("extract")
    e.add_argument("--database", required=True)
    e.add_argument("--images", required=True)
    e.add_argument("--camera-model", required=True)
    e.add_argument("--max-image-size", type=int, required=True)
    e.add_argument("--max-num-features", type=int, default=8192)
    e.add_argument("--first-octave", type=int, default=-1)
    m = sub.add_parser("match")
    m.add_argument("--database", required=True)
    m.add_argument("--matcher", choices=["sequential", "exhaustive"], required=True)
    m.add_argument("--overlap", type=int, default=10)
    m.add_argument("--quadratic", action="store_true")
    p = sub.add_parser("map")
    p.add_argument("--database", required=True)
    p.add_argument("--images", required=True)
    p.add_argument("--output", required=True)
    p.add_argument("--mapper", choices=["incremental", "global"], required=True)
    p.add_argument("--total", type=int, default=0)
    # Stability probes: the incremental mapper's first image, the global mapper's seed.
    p.add_argument("--init-image-id", type=int, default=-1)
    p.add_argument("--seed", type=int, default=-1)
    t = sub.add_parser("triangulate")
    t.add_argument("--database", required=True)
    t.add_argument("--images", required=True)
    t.add_argument("--input", required=True)
    t.add_argument("--output", required=True)
    for s in (e, m, p, t):
        s.add_argument("--threads", type=int, default=-1)
        s.add_argument("--gpu", action="store_true")
    args = parser.parse_args()
    if args.stage == "version":
        import pycolmap

        print(f"pycolmap {pycolmap.__version__}")
        return 0
    {"extract": extract, "match": match, "map": map_images, "triangulate": triangulate}[args.stage](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
