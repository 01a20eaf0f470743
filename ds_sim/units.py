"""The unit conversions of the project, in one place. Everything inside is SI; the paper's
values are in US customary units (config/testbed.yaml keeps them in comments)."""

__all__ = ['G', 'INCH', 'LB', 'PSI', 'LB_PER_IN']

G = 9.80665                  # m/s^2 per g (standard gravity)
INCH = 0.0254                # m per in
LB = 4.4482216152605         # N per lbf
PSI = LB / INCH ** 2         # Pa per psi, 6894.757293168361
LB_PER_IN = LB / INCH        # N/m per lb/in; also N s/m per lb s/in and kg per lb s^2/in
