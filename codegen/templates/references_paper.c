int @P@_references_fn(const acm_real **arg, acm_real **res, long long int *iw, acm_real *w,
                      int mem);

int @P@_references(const acm_real load_ref[@PU@_N_LOAD_REF], const acm_real load[@PU@_N_LOAD],
                   @P@_reference references[@PU@_N_AGENTS])
{
    acm_real p[3 * @PU@_N_AGENTS], v[3 * @PU@_N_AGENTS], a[3 * @PU@_N_AGENTS];
    @DECLARE references_fn@
    @CALL references_fn load_ref=load_ref load=load p=p v=v a=a@
    split_references(p, v, a, references);
    return all_finite(p, 3 * @PU@_N_AGENTS) && all_finite(v, 3 * @PU@_N_AGENTS) &&
                   all_finite(a, 3 * @PU@_N_AGENTS)
               ? @PU@_OK
               : @PU@_NOT_FINITE;
}
