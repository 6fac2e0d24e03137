/* The packed model's fields, declared once: X(name, C type) in the order of
 * the packed layout. The C core's rc_model and rc_unpack, and the Python
 * side (engine/ccore.py reads this list; engine/layout.py packs
 * engine/model.py's ModelArrays in its order) all follow it.
 */
#ifndef REDUCER_FIELDS_H
#define REDUCER_FIELDS_H

#define RC_MODEL_FIELDS(X) \
    X(mass, double) X(mfull, double) X(minv, double) X(lin_K, double) X(lin_C, double) \
    X(prescribed, int64_t) X(pos_scale, double) X(vel_scale, double) X(cmb_ptr, int64_t) \
    X(cmb_dof, int64_t) X(cmb_coef, double) X(cmb_off, double) X(el_ptr, int64_t) X(el_dof, int64_t) \
    X(el_coef, double) X(el_drive, int64_t) X(el_k, double) X(el_s, double) X(el_gap, double) \
    X(el_damp, double) X(el_e0, double) X(el_eta, double) X(el_feps, double) X(el_veps, double) \
    X(el_phase, int64_t) X(el_rp_ptr, int64_t) X(el_te_ptr, int64_t) X(el_ycmb, int64_t) \
    X(rp_el, int64_t) X(rp_order, double) X(rp_amp, double) X(rp_ph, double) X(te_el, int64_t) \
    X(te_cmb, int64_t) X(te_order, double) X(te_amp, double) X(te_ph, double) X(fr_ptr, int64_t) \
    X(fr_dof, int64_t) X(fr_coef, double) X(fr_cv, double) X(fr_tc, double) X(fr_ueps, double) \
    X(fm_x, int64_t) X(fm_y, int64_t) X(fm_mass, double) X(fm_ox, double) X(fm_oy, double) \
    X(fm_cmb, int64_t) X(el_kind, int64_t) X(el_par, double) X(el_ref, int64_t) X(bias, double) \
    X(minv_ptr, int64_t) X(minv_col, int64_t) \
    X(tn_built, double) X(el_gs, int64_t) X(el_ds, double) X(el_dsk, int64_t) X(ps_ptr, int64_t) \
    X(ps_el, int64_t) X(ps_g, double) X(cg_ptr, int64_t) X(cg_idx, int64_t) X(cg_val, double) \
    X(dl_el, int64_t) X(dl_par, double) X(ld_dof, int64_t) X(kx_ff, double) X(kx_diag, double) \
    X(tp_par, int64_t) X(tp_fld, int64_t) X(tp_idx, int64_t) X(tp_coef, double) X(tp_built, double) \
    X(fg_ptr, int64_t) X(fg_idx, int64_t) X(fg_val, double) \
    X(el_hy, int64_t) X(hy_el, int64_t) X(hy_w, double) X(fr_ts, double) X(fr_us, double) \
    X(rp_cph, double) X(rp_sph, double) X(fr_ks, int64_t) X(el_onset, double)

/* RC_F_<name>: the field's index in the layout; RC_N_FIELDS: their count */
#define RC_FIELD_INDEX(name, type) RC_F_##name,
enum { RC_MODEL_FIELDS(RC_FIELD_INDEX) RC_N_FIELDS };
#undef RC_FIELD_INDEX

#endif
