"""The energy ledger of a run: where the intruder's kinetic energy went, sample by sample.

At every sample (J; energy.py's kinetic and potential energies of the State, plus
the engine's ledger, Engine.energy_ledger):
    in  = KE_in (the intruder's kinetic energy at the impact, spin included)
          + W_g (gravity's work: the intruder's and the bed's potential-energy drop)
          + the bed's kinetic and elastic energy at the start (~0)
    out = the intruder's and the bed's kinetic energy now (spin included)
          + elastic energy now (contacts, bonds: the reference; pymunk has none)
          + the glass's viscous and static losses (bed, intruder)
          + the contacts' losses (reference: dashpots, sliding, from the contact
            forces; pymunk: the contact impulses' work) + bonds (flexible rods)
    residual = in - out; the ledger closes when |residual| / KE_in is small.
bed_carried = the bed's kinetic-energy gain, its lift (potential-energy gain) and
its grains' glass losses: what the bed carried away from the intruder, besides the
contact losses (which neither engine splits into bed-bed and bed-intruder).
Off unless asked for (simulate(energy=True), ``pymgran run --energy``).
"""

from __future__ import annotations

import numpy as np

from ...model.errors import SceneError
from ...physics.energy import mechanical, potential
from .base import Observer

GLASS = ("glass_viscous_bed", "glass_viscous_intruder", "glass_static_bed", "glass_static_intruder")
COLUMNS = (
    "t_s",
    "intruder_kinetic_j",
    "bed_kinetic_j",
    "gravity_work_j",
    *(g + "_j" for g in GLASS),
    "contacts_j",
    "bonds_j",
    "elastic_j",
    "bed_carried_j",
    "residual_j",
)


class EnergyLedger(Observer):
    needs_bed = True

    def __init__(self, bed):
        self.bed_mass = np.asarray(bed.mass, float)
        self.rows: list[dict] = []
        self._first = None

    def start(self, engine, scene, layout):
        if not engine.supports_energy_ledger:
            raise SceneError(f"the {engine.name} engine keeps no energy ledger")
        self.engine, self.engine_name = engine, engine.name
        self.g = scene.drop.gravity_m_s2
        self.mass = np.asarray(layout.bead_mass, float)
        engine.enable_energy_ledger()

    def _terms(self, state) -> dict:
        mech = mechanical(state, self.mass, self.bed_mass, self.g)
        pe_i = potential(self.mass, state.intruder_pos, self.g)
        book = self.engine.energy_ledger()
        ke_b = mech["kinetic"] - mech["intruder_kinetic"]
        return {
            **book,
            "t": state.t,
            "ke_i": mech["intruder_kinetic"] + book["spin_intruder"],
            "ke_b": ke_b + book["spin_bed"],
            "pe_i": pe_i,
            "pe_b": mech["potential"] - pe_i,
            "elastic": book["elastic"] or 0.0,
        }

    def observe(self, state):
        x = self._terms(state)
        if self._first is None:
            self._first = x
        f = self._first
        w_g = (f["pe_i"] - x["pe_i"]) + (f["pe_b"] - x["pe_b"])
        glass = sum(x[g] for g in GLASS)
        losses = glass + x["contacts"] + (x["bonds"] or 0.0)
        resid = (f["ke_i"] + f["ke_b"] + f["elastic"] + w_g) - (x["ke_i"] + x["ke_b"] + x["elastic"] + losses)
        self.rows.append(
            {
                "t_s": x["t"],
                "intruder_kinetic_j": x["ke_i"],
                "bed_kinetic_j": x["ke_b"],
                "gravity_work_j": w_g,
                **{g + "_j": x[g] for g in GLASS},
                "contacts_j": x["contacts"],
                "bonds_j": x["bonds"],
                "elastic_j": x["elastic"],
                "bed_carried_j": (x["ke_b"] - f["ke_b"])
                + (x["pe_b"] - f["pe_b"])
                + x["glass_viscous_bed"]
                + x["glass_static_bed"],
                "residual_j": resid,
                "_gravity_intruder": f["pe_i"] - x["pe_i"],
                "_gravity_bed": f["pe_b"] - x["pe_b"],
                "_contacts_normal": x["contacts_normal"],
            }
        )
        return None

    def summary(self) -> dict:
        """result.json's "energy": the ledger at the end of the run, J, and how well it closed."""
        if not self.rows:
            return {}
        end, ke_in = self.rows[-1], self._first["ke_i"]
        res = np.array([r["residual_j"] for r in self.rows])
        worst = int(np.argmax(np.abs(res)))
        return {
            "engine": self.engine_name,
            "ke_in_j": ke_in,
            "gravity_work_intruder_j": end["_gravity_intruder"],
            "gravity_work_bed_j": end["_gravity_bed"],
            **{g + "_j": end[g + "_j"] for g in GLASS},
            "contacts_j": end["contacts_j"],
            "contacts_source": "dashpots and sliding (reference kernel)"
            if self.engine_name == "reference"
            else "the contact impulses' work (pymunk)",
            "contacts_normal_j": end["_contacts_normal"],
            "bonds_j": end["bonds_j"],
            "elastic_change_j": end["elastic_j"] - self._first["elastic"],
            "intruder_kinetic_end_j": end["intruder_kinetic_j"],
            "bed_kinetic_end_j": end["bed_kinetic_j"],
            "bed_carried_j": end["bed_carried_j"],
            "residual_j": end["residual_j"],
            "residual_rel": end["residual_j"] / ke_in if ke_in > 0 else None,
            "residual_max_rel": float(abs(res[worst]) / ke_in) if ke_in > 0 else None,
            "residual_max_t_s": self.rows[worst]["t_s"],
        }

    def write_csv(self, path) -> None:
        from ..tables import write_csv

        write_csv(path, self.rows, COLUMNS)


def summary_line(e: dict) -> str:
    """The run summary's line for result.json's energy (mJ)."""
    mj = lambda k: (e.get(k) or 0.0) * 1e3  # noqa: E731
    glass = sum(mj(g + "_j") for g in GLASS)
    rel = e.get("residual_rel")
    return (
        f"energy: in {mj('ke_in_j'):.3f} mJ + gravity {mj('gravity_work_intruder_j') + mj('gravity_work_bed_j'):.3f}"
        f" mJ -> glass {glass:.3f} (static {mj('glass_static_intruder_j') + mj('glass_static_bed_j'):.3f}), "
        f"contacts {mj('contacts_j'):.3f}, bed carried {mj('bed_carried_j'):.3f} mJ; residual "
        f"{mj('residual_j'):.3f} mJ ({'-' if rel is None else f'{rel * 100:.2f} %'} of the energy in)"
    )
