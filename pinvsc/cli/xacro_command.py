"""``pinvsc expand``: the URDF pinvsc makes of a xacro file, and the xacro flags ``init`` shares.

``pinvsc expand FILE --xacro-arg NAME:=VALUE --package-dir DIR -o FILE.urdf``
expands ``FILE`` as every loader does (:func:`pinvsc.model.xacro_files.expand`:
pinvsc's restricted evaluator, ``$(find PKG)`` answered from the package
folders, no ROS needed) and writes the URDF, or prints it without ``-o``.
It is the command a missing-argument error prints. Only argparse is imported
here before a command runs.
"""

from __future__ import annotations

import sys
from pathlib import Path


def add_xacro_flags(p, what: str = "--urdf") -> None:
    """``--package-dir``, ``--xacro-arg`` and ``--xacro``, as ``init`` and ``expand`` take them."""
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                   help="folder that contains the packages of package:// meshes and $(find PKG) "
                        "(the folder holding PKG/; repeatable)")
    p.add_argument("--xacro-arg", action="append", default=[], metavar="NAME:=VALUE",
                   help=f"an argument of a xacro {what} (repeatable), e.g. --xacro-arg prefix:=left_")
    p.add_argument("--xacro", action="store_true", default=None,
                   help=f"expand {what} as xacro although its name does not end in .xacro (a xacro file is "
                        "code; pinvsc evaluates only what docs/bring-your-own-arm.md lists)")


def add_expand_parser(sub) -> None:
    p = sub.add_parser("expand", help="write the URDF pinvsc makes of a xacro file ($(find PKG) from "
                                      "--package-dir, no ROS needed)")
    p.add_argument("file", help="the xacro file (.xacro, .urdf.xacro; another name with --xacro)")
    add_xacro_flags(p, "FILE")
    p.add_argument("-o", "--out", default=None, help="URDF file to write (default: print it)")
    p.set_defaults(command_name="expand", command_module="pinvsc.cli.xacro_command")


def cmd_expand(args) -> int:
    from pinvsc.cli.setup import xacro_flags
    from pinvsc.errors import OutputError, RobotFileError
    from pinvsc.io import check_output_file, write_text
    from pinvsc.model.urdf import NOT_READ_AS_XACRO
    from pinvsc.model.xacro_files import expand, is_xacro

    source = Path(args.file)
    if not source.is_file():
        raise RobotFileError(f"expand: {args.file!r} does not exist or is not a file", file=args.file)
    if not is_xacro(source, args.xacro):
        raise RobotFileError(f"expand: {args.file!r} is not named .xacro: {NOT_READ_AS_XACRO}", file=args.file)
    if args.out is not None:
        check_output_file(args.out, "-o")
        if Path(args.out).resolve() == source.resolve():
            raise OutputError(f"-o {args.out!r} is the xacro file itself: give another name, e.g. "
                              f"{source.with_suffix('').name}.urdf")
    text = expand(source, [str(Path(d).resolve()) for d in args.package_dir], xacro_flags(args.xacro_arg))
    if args.out is None:
        sys.stdout.write(text.decode("utf-8"))
        return 0
    write_text(args.out, text.decode("utf-8"))
    print(f"wrote {args.out} (the URDF of {args.file}; {text.count(b'<link ')} links, "
          f"{text.count(b'<joint ')} joints)")
    return 0
