/* drillopt lane kernel: the driver of the chunk (drillopt.dynamics.lanekernel fills in the name and the series).
 * Blocks of L lanes of the batch; each block advances STEPS steps with its state nonzero-major
 * (entry i of lane l at i*L+l); the per-column parts of the step are the lane_* functions above.
 * Inputs and outputs are those of the CasADi chunk (kernel.batch_kernel), column-major. */
EXPORT int $name(const double** arg, double** res, casadi_int* iw, double* w, int mem) {
  (void) iw; (void) w; (void) mem;
  /* the step's state and the iterate in two buffers each, swapped instead of copied */
  double XA[N3*L], XB[N3*L], ACCA[NA*L], ACCB[NA*L], ALA[L], ALB[L], PP[NP*L], FC[NF*L];
  double QT[N*L], VT[N*L], AL[N*L], LL[L], TL[L], AKA[N*L], FKA[N*L], AKB[N*L], FKB[N*L];
  static const double ZEROS[N*L];
  double *X = XA, *X1 = XB, *ACC = ACCA, *ACC1 = ACCB, *ALIVE = ALA, *ALIVE1 = ALB, *tmp;
  double ERR[L], DONE[L], ITS[L], CONV[L], S[L], LAM[L];
  double LAT[NN*L], FN[NN*L], MLAT[L], MFN[L];
  double OBS[N_SCALAR][L];
  /* the time and the control vector once per lane for lane_observe: GCC 12 does not vectorise
   * a select whose condition is loop-invariant, as it would be of values shared by the lanes */
  double T1[L], CTL[4*L];
  for (int i = 0; i < 4; ++i) for (int l = 0; l < L; ++l) CTL[i*L+l] = arg[5][i];
  const double t0 = arg[3][0];
  /* the series' row stride: columns per step in the caller's buffers (0: this batch) */
  const long RS = arg[5][4] > 0 ? (long) arg[5][4] : NB;
#if REPLICATE
  /* the predictor's matrices once per lane (lanekernel.REPLICATE_MAX_LANES) */
  double CR[NNZ_C*L], KR[NNZ_K*L], PR[NNZ_P*L];
  for (int i = 0; i < NNZ_C; ++i) for (int l = 0; l < L; ++l) CR[i*L+l] = arg[ARG_C][i];
  for (int i = 0; i < NNZ_K; ++i) for (int l = 0; l < L; ++l) KR[i*L+l] = arg[ARG_K][i];
  for (int i = 0; i < NNZ_P; ++i) for (int l = 0; l < L; ++l) PR[i*L+l] = arg[ARG_P][i];
#else
  const double *CR = arg[ARG_C], *KR = arg[ARG_K], *PR = arg[ARG_P];
#endif
  for (int b0 = 0; b0 < NB; b0 += L) {
    /* the last block is padded with copies of its last column (results dropped) */
    const int r = (NB - b0) < L ? (NB - b0) : L;
    for (int l = 0; l < L; ++l) {
      const int c = b0 + (l < r ? l : r - 1);
      for (int i = 0; i < N3; ++i) X[i*L+l] = arg[0][c*N3+i];
      for (int i = 0; i < NA; ++i) ACC[i*L+l] = arg[1][c*NA+i];
      ALIVE[l] = arg[2][c];
      for (int i = 0; i < NP; ++i) PP[i*L+l] = arg[4][c*NP+i];
      for (int i = 0; i < NF; ++i) FC[i*L+l] = arg[6][c*NF+i];
    }
    for (int k = 0; k < STEPS; ++k) {
      double t1 = t0 + HK[k];
      {
        const double* a[] = {X, &t1, PP, FC, CR, KR, PR, arg[ARG_PL]};
        double* o[] = {QT, VT, AL, LL, TL};
        lane_pre(a, o);
      }
      /* the first iterate: the step's acceleration a_k (read where it is) and zero forces */
      const double *AK = X + 2*N*L, *FK = ZEROS;
      double *AK2 = AKA, *FK2 = FKA;
      for (int l = 0; l < L; ++l) { DONE[l] = 1.0 - ALIVE[l]; ITS[l] = 0.0; }
      for (int it = 0; it < MAX_ITER; ++it) {
        int all_done = 1;
        for (int l = 0; l < L; ++l) {
          ITS[l] += 1.0 - DONE[l];
          if (DONE[l] == 0) all_done = 0;
        }
        if (all_done) break;  /* the remaining iterations leave every lane as it is */
        int use_free = 0;
#if WITH_CONTACT
        {
          /* no lane can touch the wall: the contact-free body (the same bits) */
          const double* a[] = {QT, AK};
          double* o[] = {S};
          lane_measure(a, o);
          double m = -INFINITY;
          for (int l = 0; l < L; ++l) m = (S[l] > m || m != m) ? S[l] : m;
          use_free = m < FREE_BOUND;
        }
#endif
        {
          const double* a[] = {AK, FK, QT, VT, AL, arg[ARG_P], arg[ARG_PB], arg[ARG_G], PP,
                               BODY_TLIN DONE};
          double* o[] = {AK2, FK2, ERR};
#if WITH_CONTACT
          if (use_free) lane_body_free(a, o); else lane_body(a, o);
#else
          (void) use_free;
          lane_body(a, o);
#endif
        }
        AK = AK2; AK2 = (AK2 == AKA) ? AKB : AKA;
        FK = FK2; FK2 = (FK2 == FKA) ? FKB : FKA;
        for (int l = 0; l < L; ++l) DONE[l] = (DONE[l] != 0 || ERR[l] < TOL) ? 1.0 : 0.0;
      }
      {
        const double* a[] = {QT, VT, AK, FK, LL, TL, PP, arg[ARG_PL]};
        double* o[] = {X1, LAM};
        lane_post(a, o);
      }
      for (int l = 0; l < L; ++l) CONV[l] = (DONE[l] != 0 && ALIVE[l] != 0) ? 1.0 : 0.0;
      {
        /* every lateral coordinate exactly zero: the lateral outputs are exactly zero */
        double nonzero = 0;
        for (int j = 0; j < N_LAT; ++j)
          for (int l = 0; l < L; ++l) nonzero += (X1[LAT_COLS[j]*L+l] != 0) ? 1. : 0.;
        if (nonzero == 0) {
          memset(LAT, 0, sizeof(LAT));
          memset(FN, 0, sizeof(FN));
          memset(MLAT, 0, sizeof(MLAT));
          memset(MFN, 0, sizeof(MFN));
        } else {
          const double* a[] = {X1};
          double* o[] = {LAT, FN, MLAT, MFN};
          lane_lateral(a, o);
        }
      }
      {
        for (int l = 0; l < L; ++l) T1[l] = t1;
        const double* a[] = {X1, X, LAM, ITS, CONV, ALIVE, T1, PP, CTL, ACC, MLAT, MFN};
        double* o[3 + N_SCALAR] = {0, ALIVE1, ACC1};  /* the state: X1 (not written) */
        for (int j = 0; j < N_SCALAR; ++j) o[3 + j] = OBS[j];
        lane_observe(a, o);
      }
      /* the step's series of the block's r real lanes (a lane's value at k*RS + its column) */
$writes
      tmp = X; X = X1; X1 = tmp;
      tmp = ACC; ACC = ACC1; ACC1 = tmp;
      tmp = ALIVE; ALIVE = ALIVE1; ALIVE1 = tmp;
    }
    for (int l = 0; l < r; ++l) {
      const int c = b0 + l;
      if (res[0]) for (int i = 0; i < N3; ++i) res[0][c*N3+i] = X[i*L+l];
      if (res[1]) for (int i = 0; i < NA; ++i) res[1][c*NA+i] = ACC[i*L+l];
      if (res[2]) res[2][c] = ALIVE[l];
    }
  }
  return 0;
}

/* CasADi's calling convention for an external Function */
EXPORT int ${name}_checkout(void) { return 0; }
EXPORT void ${name}_release(int mem) { (void) mem; }
EXPORT void ${name}_incref(void) {}
EXPORT void ${name}_decref(void) {}
EXPORT casadi_int ${name}_n_in(void) { return N_IN; }
EXPORT casadi_int ${name}_n_out(void) { return N_OUT; }
EXPORT const char* ${name}_name_in(casadi_int i) {
  return (i >= 0 && i < N_IN) ? NAMES_IN[i] : 0;
}
EXPORT const char* ${name}_name_out(casadi_int i) {
  return (i >= 0 && i < N_OUT) ? NAMES_OUT[i] : 0;
}
EXPORT const casadi_int* ${name}_sparsity_in(casadi_int i) {
  return (i >= 0 && i < N_IN) ? SP_IN[i] : 0;
}
EXPORT const casadi_int* ${name}_sparsity_out(casadi_int i) {
  return (i >= 0 && i < N_OUT) ? SP_OUT[i] : 0;
}
EXPORT int ${name}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                        casadi_int* sz_w) {
  if (sz_arg) *sz_arg = N_IN;
  if (sz_res) *sz_res = N_OUT;
  if (sz_iw) *sz_iw = 0;
  if (sz_w) *sz_w = 0;
  return 0;
}
