#!/usr/bin/env python3
"""Writes the reader corpus (bad/ and good/, CSV + .expect) with exact bytes. Run from this
directory after editing a case; the generated files are committed, this script documents them."""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
bad, good = {}, {}


def B(name, content, status, line, col, msg, **opts):
    bad[name] = (content if isinstance(content, bytes) else content.encode(), status, line, col, msg, opts)


def G(name, content, rows, first, last, **opts):
    # first/last: "time stretch stress" in SI, 'none' for an absent column
    good[name] = (content if isinstance(content, bytes) else content.encode(), rows, first, last, opts)


T = "time [s],stretch,stress [kPa]\n"
ok_rows = "0,1,0\n1,1.1,10\n2,1.2,20\n3,1.3,30\n"
ZH = "时间,位移,力"  # time, displacement, force (the Zhao header)

B("empty", b"", "DEAP_EPARSE", 0, 0, "empty file")
B("only_comments", "# exported by nobody\n\n   \n# nothing here\n", "DEAP_EPARSE", 0, 0, "only blank or comment lines")
B("header_only", T, "DEAP_EDATA", 1, 0, "no data rows after the header on line 1")
B("header_units_only", "time,displacement,force\r\n(s),(mm),(N)\r\n\r\n", "DEAP_EDATA", 2, 0, "no data rows", gauge_mm=80, area_mm2=22)
B("text_in_number", T + "0,1,0\n1,abc,10\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 2, "expected a number (stretch, dimensionless), found 'abc'")
B("empty_field", T + "0,1,0\n1,1.1,\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 3, "empty field; expected a number (stress in kPa)")
B("nan_value", T + "0,1,0\n1,1.1,NaN\n2,1.2,20\n3,1.3,30\n", "DEAP_EDATA", 3, 3, "non-finite value 'NaN'")
B("inf_value", T + "0,1,0\n1,1.1,10\n2,-inf,20\n3,1.3,30\n", "DEAP_EDATA", 4, 2, "non-finite value '-inf'")
B("overflow", T + "0,1,0\n1,1.1,1e999\n2,1.2,20\n3,1.3,30\n", "DEAP_EDATA", 3, 3, "overflows a double")
B("hex_number", T + "0,1,0\n1,1.1,0x1A\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 3, "found '0x1A'")
B("comma_decimal_in_comma_file", T + "0,1,0\n1,\"1,1\",10\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 2, "decimal commas are read only in ';'-delimited files")
B("semicolon_text", "time [s];stretch;stress [kPa]\n0;1;0\n1;1,1;10\n2;1,2;2O\n3;1,3;30\n", "DEAP_EPARSE", 4, 3, "found '2O'")
B("too_few_rows", T + "0,1,0\n1,1.1,10\n2,1.2,20\n", "DEAP_EDATA", 4, 0, "only 3 data rows; at least 4 are needed")
B("time_backwards", T + "0,1,0\n1,1.1,10\n0.5,1.2,20\n3,1.3,30\n", "DEAP_EDATA", 4, 1, "time 0.5 s is less than 1 s on line 3")
B("time_duplicate", T + "0,1,0\n1,1.1,10\n1,1.2,20\n3,1.3,30\n", "DEAP_EDATA", 4, 1, "equals 1 s on line 3 (duplicate time stamp)")
B("stretch_zero", T + "0,1,0\n1,1.1,10\n2,0,20\n3,1.3,30\n", "DEAP_EDATA", 4, 2, "stretch 0 is not positive")
B("strain_below_minus_one", "strain [%],stress [MPa]\n0,0\n10,1\n-150,2\n30,3\n", "DEAP_EDATA", 4, 1, "stretch -0.5 is not positive")
B("compression", T + "0,1,0\n1,0.99,-10\n2,0.95,-20\n3,0.9,-30\n", "DEAP_EDATA", 3, 2, "compression in a tensile test")
B("ragged_short", T + "0,1,0\n1,1.1\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 3, "ragged row: 2 fields, expected 3")
B("ragged_long", T + "0,1,0\n1,1.1,10\n2,1.2,20,7\n3,1.3,30\n", "DEAP_EPARSE", 4, 4, "ragged row: 4 fields, expected 3")
B("unterminated_quote", T + "0,1,0\n1,\"1.1,10\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 2, "unterminated quoted field")
B("misplaced_quote", T + "0,1,0\n1,1.1,\"10\"x\n2,1.2,20\n3,1.3,30\n", "DEAP_EPARSE", 3, 3, "misplaced quote")
B("nul_byte", (T + "0,1,0\n1,1.1,10\n").encode() + b"2,1\x002,20\n3,1.3,30\n", "DEAP_EPARSE", 4, 0, "NUL byte at byte 4")
B("binary_garbage", (T + "0,1,0\n").encode() + bytes([0x89, 0x50, 0x4e, 0x47, 0xff, 0xfe, 0x01, 0x80]) + b"\n1,1.1,10\n", "DEAP_EPARSE", 3, 0, "control byte 0x01")
B("invalid_utf8", (T + "0,1,0\n1,1.1,10\n").encode() + b"2,1.2,2\xff0\n3,1.3,30\n", "DEAP_EPARSE", 4, 0, "invalid byte 0xFF at byte 8 of the line (not UTF-8 text)")
B("utf16", "time,stretch,stress [Pa]\n0,1,0\n".encode("utf-16"), "DEAP_EPARSE", 1, 0, "UTF-16 text")
B("unknown_unit", "time [s],stretch,stress [atm]\n" + ok_rows, "DEAP_EUNITS", 1, 3, "unknown unit 'atm' for stress")
B("unknown_unit_row", "time,displacement,force\n(s),(furlong),(N)\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n", "DEAP_EUNITS", 2, 2, "unknown unit 'furlong' for displacement", gauge_mm=80, area_mm2=22)
B("wrong_dimension", "time [mm],stretch,stress [kPa]\n" + ok_rows, "DEAP_EUNITS", 1, 1, "unit 'mm' is not a unit of time")
B("case_matters", "time [s],stretch,stress [mpa]\n" + ok_rows, "DEAP_EUNITS", 1, 3, "ambiguous unit 'mpa' for stress: the case of its first letter decides between milli (m) and mega (M)")
B("case_matters_milli", "time [s],stretch,stress [mPa]\n" + ok_rows, "DEAP_EUNITS", 1, 3, "ambiguous unit 'mPa'")
B("case_matters_time", "time [MS],stretch,stress [kPa]\n" + ok_rows, "DEAP_EUNITS", 1, 1, "ambiguous unit 'MS' for time")
# issue 13 #3: two units in one header
B("two_units_time", "time [s] (ms),stretch,stress [kPa]\n" + ok_rows, "DEAP_EUNITS", 1, 1, "two units in one header, 's' and 'ms'; keep one")
B("two_units_stress", "time [s],stretch,stress [Pa] (kPa)\n" + ok_rows, "DEAP_EUNITS", 1, 3, "two units in one header, 'Pa' and 'kPa'")
# issue 13 #2: strain in percent written without its unit
B("strain_percent_no_unit", "time [s],strain,stress [kPa]\n0,0,0\n1,100,10\n2,200,20\n3,300,30\n", "DEAP_EUNITS", 5, 2, "strain 300 read as a fraction (no unit) is a stretch of 301, beyond any elastomer test: values like these are percent; write 'strain [%]'")
B("strain_percent_dash", "time [s],strain [-],stress [kPa]\n0,0,0\n1,12,10\n2,11,20\n3,30,30\n", "DEAP_EUNITS", 5, 2, "write 'strain [%]'")
# issue 13 #1: true stress without a deformation column to convert it
B("true_stress_no_stretch", "time [s],true stress [kPa]\n0,0\n1,50\n2,45\n3,40\n4,38\n5,37\n", "DEAP_EDATA", 1, 2, "true (Cauchy) stress needs a stretch, strain or displacement column", kind="relaxation")
B("stretch_percent", "time [s],stretch [%],stress [kPa]\n" + ok_rows, "DEAP_EUNITS", 1, 2, "not a percentage")
B("missing_unit", "time,displacement,force\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n", "DEAP_EUNITS", 1, 2, "no unit for displacement", gauge_mm=80, area_mm2=22)
B("inconsistent_units", "time [s],stretch,stress [kPa]\n(s),(-),(MPa)\n" + ok_rows, "DEAP_EUNITS", 2, 3, "'kPa' in the header on line 1 but 'MPa' in the units row")
B("missing_gauge", "time [s],displacement [mm],stress [kPa]\n" + ok_rows, "DEAP_EINVAL", 1, 2, "(option gauge_length_m)")
B("missing_area", "time [s],stretch,force [N]\n" + ok_rows, "DEAP_EINVAL", 1, 3, "(option area_m2)")
B("missing_both_geometry", (ZH + "\n(s),(mm),(N)\n" + ok_rows).encode("gbk"), "DEAP_EINVAL", 1, 2, "(option gauge_length_m); force data need the cross-section area")
B("no_stress_column", "time [s],stretch,temperature [K]\n" + ok_rows, "DEAP_EPARSE", 1, 0, "no stress or force column")
B("no_stretch_column", "time [s],stress [kPa]\n0,0\n1,1\n2,2\n3,3\n", "DEAP_EPARSE", 1, 0, "no stretch, strain or displacement column")
B("no_header", ok_rows, "DEAP_EPARSE", 1, 1, "expected a header row naming the columns")
B("two_deformation_columns", "time [s],stretch,strain,stress [kPa]\n0,1,0,0\n1,1.1,0.1,10\n2,1.2,0.2,20\n3,1.3,0.3,30\n", "DEAP_EPARSE", 1, 3, "two stretch/strain/displacement columns: 2 'stretch' and 3 'strain'")
B("override_unknown_role", T + ok_rows, "DEAP_EINVAL", 1, 2, "unknown role 'lenght'", columns="time[s],lenght[mm],stress[kPa]")
B("override_count", T + ok_rows, "DEAP_EINVAL", 1, 0, "names 2 columns but the file has 3", columns="time[s],stretch")
B("override_unknown_unit", T + ok_rows, "DEAP_EUNITS", 1, 3, "unknown unit 'kpas' for stress", columns="time[s],stretch,stress[kpas]")
R = "time [s],stretch,stress [kPa]\n"
B("relax_no_time", "stretch,stress [kPa]\n1,0\n1.5,10\n1.5,9\n1.5,8\n1.5,7\n", "DEAP_EDATA", 1, 0, "a relaxation test needs a time column", kind="relaxation")
B("relax_no_hold", R + "0,1,0\n1,1.1,10\n2,1.2,20\n3,1.3,30\n4,1.4,40\n5,1.5,50\n", "DEAP_EDATA", 7, 2, "no hold phase: stretch rises until the end of the test", kind="relaxation")
B("relax_unloaded", R + "0,1,0\n1,1.5,50\n2,1.5,45\n3,1.5,40\n4,1.2,20\n5,1.0,0\n", "DEAP_EDATA", 7, 2, "no hold phase: stretch ends at 1, not held near its peak 1.5 (line 3)", kind="relaxation")
B("relax_short_hold", R + "0,1,0\n1,1.25,25\n2,1.5,50\n2.5,1.5,45\n3,1.5,40\n3.5,1.5,38\n", "DEAP_EDATA", 7, 1, "hold of 1.5 s (lines 4-7) is shorter than the ramp of 2 s (lines 2-4)", kind="relaxation")
B("relax_not_decreasing", R + "0,1,0\n1,1.5,50\n2,1.5,50\n3,1.5,51\n4,1.5,52\n5,1.5,53\n", "DEAP_EDATA", 7, 3, "stress does not decrease during the hold", kind="relaxation")
B("relax_hold_wanders", R + "0,1,0\n1,1.5,50\n2,1.5,45\n3,1.3,40\n4,1.5,38\n5,1.5,37\n", "DEAP_EDATA", 5, 2, "leaves the hold level 1.5", kind="relaxation")

G("semicolon_decimal_comma", "\ufefftime [ms];strain [%];stress [kPa]\r\n# from a German machine\r\n0;0;0\r\n250;10,5;1,5\r\n\r\n500;20;3\r\n750;30;4,25\r\n", 4, "0 1 0", "0.75 1.3 4250")
G("gbk_header_units_row", b'\r\n' + ZH.encode("gbk") + b'\r\n(s),(mm),(N)\r\n"0.0000","0.0000","-0.0012"\r\n"0.0200","8.0000","0.2200"\r\n"0.0400","16.0000","0.4400"\r\n"0.0600","40.0000","1.1000"\r\n\r\n', 4, "0 1 -54.545454545454547", "0.06 1.5 50000", gauge_mm=80, area_mm2=22)
G("tab_minutes_mpa", "time (min)\tstretch\tstress (MPa)\n0\t1\t0\n0.5\t1.5\t0.25\n1\t2\t0.5\n1.5\t2.5\t1\n", 4, "0 1 0", "90 2.5 1000000")
G("relaxation_no_stretch", "# step relaxation\ntime [s],force [mN]\n0,100\n1,80\n2,70\n3,65\n4,62\n", 5, "0 none 4545.4545454545451", "4 none 2818.181818181818", kind="relaxation", area_mm2=22)
G("override_no_header", "1;0;0;0\n2;1;1;10\n3;2;2;20\n4;3;3;30\n", 4, "0 1 0", "3 1.0375 30000", columns="skip,time[s],displacement[mm],force[kN]", gauge_mm=80, area_mm2=1000000)

# issue 13 #1: true (Cauchy) stress converted to nominal = true / stretch
G("true_stress_mpa", "stretch,True Stress (MPa)\n1,0\n2,2\n3,6\n4,12\n", 4, "none 1 0", "none 4 3000000")
G("cauchy_stress_strain_pa", "time [s],strain [%],cauchy stress [Pa]\n0,0,0\n1,100,10\n2,150,25\n3,300,40\n", 4, "0 1 0", "3 4 10")
# issue 13 #13: case-insensitive units where unambiguous, US customary units
G("units_any_case", "TIME [S],Stretch,Stress (KPA)\n0,1,0\n1,1.5,0.5\n2,2,1\n3,2.5,1.5\n", 4, "0 1 0", "3 2.5 1500")
G("units_us_customary", "time [us],displacement [in],force [lbf]\n0,0,0\n1000000,0.5,1\n2000000,1,2\n3000000,2,4\n", 4, "0 1 0", "3 3 17792886.461042", gauge_mm=25.4, area_mm2=1)
G("units_psi", "time [ms],stretch,stress [psi]\n0,1,0\n500,1.5,1\n1000,2,2\n1500,2.5,4\n", 4, "0 1 0", "1.5 2.5 27579.029172673444")

for sub, cases in (("bad", bad), ("good", good)):
    os.makedirs(os.path.join(HERE, sub), exist_ok=True)
    for name, case in cases.items():
        content = case[0]
        with open(os.path.join(HERE, sub, name + ".csv"), "wb") as f:
            f.write(content)
        with open(os.path.join(HERE, sub, name + ".expect"), "w") as f:
            if sub == "bad":
                _, status, line, col, msg, opts = case
                f.write(f"status {status}\nline {line}\ncolumn {col}\nmessage {msg}\n")
            else:
                _, rows, first, last, opts = case
                f.write(f"status DEAP_OK\nrows {rows}\nfirst {first}\nlast {last}\n")
            for k, v in opts.items():
                f.write(f"{k} {v}\n")
print(len(bad), "bad,", len(good), "good")
