"""``railcosim contact hertz|creep``: Hertz contact and creep-force curves from the command line."""
from __future__ import annotations

import argparse
import math

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="contact_command", required=True)
    p = sub.add_parser("hertz", help="Hertz contact ellipse, pressure, approach and stiffness at one load")
    _geometry_arguments(p)
    p = sub.add_parser("creep", help="creep force against longitudinal creepage (table, optional plot)")
    _geometry_arguments(p)
    p.add_argument("--law", choices=("linear", "fastsim", "she"), default="fastsim")
    p.add_argument("--mu", type=float, default=0.3, help="friction coefficient")
    p.add_argument("--xi-max", type=float, default=0.01, help="largest longitudinal creepage")
    p.add_argument("--eta", type=float, default=0.0, help="lateral creepage")
    p.add_argument("--phi", type=float, default=0.0, help="spin creepage (1/m)")
    p.add_argument("--points", type=int, default=21)
    p.add_argument("--plot", help="write the curve to this PNG")


def _geometry_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--load", type=float, default=115e3, help="normal load (N)")
    p.add_argument("--wheel-radius", type=float, default=0.46, help="wheel rolling radius (m)")
    p.add_argument("--rail-radius", type=float, default=0.30, help="rail crown radius (m)")
    p.add_argument("--E", type=float, default=210e9, help="Young's modulus of both bodies (Pa)")
    p.add_argument("--nu", type=float, default=0.3, help="Poisson's ratio of both bodies")


def _contact(args):
    from contact_model.hertz import HertzGeometry, hertz_contact

    geometry = HertzGeometry(wheel_radius_x=args.wheel_radius, rail_radius_y=args.rail_radius, E_wheel=args.E,
                             E_rail=args.E, nu_wheel=args.nu, nu_rail=args.nu)
    return hertz_contact(geometry, args.load)


def run(args: argparse.Namespace) -> int:
    c = _contact(args)
    if args.contact_command == "hertz":
        print(f"a={c.a:.6g} b={c.b:.6g} p0={c.p0:.6g} approach={c.approach:.6g} C_H={c.C_H:.6g} stiffness={c.stiffness:.6g}")
        return 0
    from contact_model.tangential_contact import CREEP_LAWS

    law = CREEP_LAWS[args.law]
    G = args.E / (2 * (1 + args.nu))
    xis = np.linspace(0.0, args.xi_max, args.points)
    rows = [law(c.a, c.b, args.load, float(xi), args.eta, args.phi, G, args.nu, args.mu) for xi in xis]
    print(f"# {args.law}: N={args.load:g} N, a={c.a:.4g} m, b={c.b:.4g} m, mu={args.mu:g}, eta={args.eta:g}, phi={args.phi:g} 1/m")
    print("xi,Fx_N,Fy_N,Fx_over_muN,adhesion")
    for xi, r in zip(xis, rows):
        print(f"{xi:.6g},{r.Fx:.6g},{r.Fy:.6g},{r.Fx / (args.mu * args.load) if args.mu > 0 else math.nan:.6g},{r.adhesion:.4g}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(xis, [-r.Fx / (args.mu * args.load) for r in rows], label=f"{args.law}")
        ax.set_xlabel("longitudinal creepage xi (-)")
        ax.set_ylabel("-Fx / (mu N)")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        plt.close(fig)
        print(f"plot written to {args.plot}")
    return 0
