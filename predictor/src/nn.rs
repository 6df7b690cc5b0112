//! Small differentiable building blocks on candle's basic ops (candle-nn's fused layer norm and
//! softmax have no backward pass, so they cannot be trained through).

use candle_core::{D, Module, Tensor};
use candle_nn::{Init, Linear, VarBuilder, linear};

/// Layer normalisation over the last dimension.
#[derive(Debug, Clone)]
pub struct Ln {
    w: Tensor,
    b: Tensor,
}

impl Ln {
    pub fn new(d: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Ln {
            w: vb.get_with_hints(d, "weight", Init::Const(1.0))?,
            b: vb.get_with_hints(d, "bias", Init::Const(0.0))?,
        })
    }
}

impl Module for Ln {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mean = x.mean_keepdim(D::Minus1)?;
        let xc = x.broadcast_sub(&mean)?;
        let var = xc.sqr()?.mean_keepdim(D::Minus1)?;
        xc.broadcast_div(&(var + 1e-5)?.sqrt()?)?.broadcast_mul(&self.w)?.broadcast_add(&self.b)
    }
}

/// Two linear layers with a GELU between.
#[derive(Debug, Clone)]
pub struct Mlp {
    a: Linear,
    b: Linear,
}

impl Mlp {
    pub fn new(i: usize, h: usize, o: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Mlp { a: linear(i, h, vb.pp("fc1"))?, b: linear(h, o, vb.pp("fc2"))? })
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.b.forward(&self.a.forward(x)?.gelu()?)
    }
}

/// Multi-head attention; `bias` (broadcastable to B×H×Nq×Nk) is added to the logits before the softmax.
#[derive(Debug, Clone)]
pub struct Attention {
    q: Linear,
    k: Linear,
    v: Linear,
    o: Linear,
    heads: usize,
}

impl Attention {
    pub fn new(d: usize, heads: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Attention {
            q: linear(d, d, vb.pp("q"))?,
            k: linear(d, d, vb.pp("k"))?,
            v: linear(d, d, vb.pp("v"))?,
            o: linear(d, d, vb.pp("o"))?,
            heads,
        })
    }

    fn split(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let (b, n, d) = x.dims3()?;
        x.reshape((b, n, self.heads, d / self.heads))?.transpose(1, 2)?.contiguous()
    }

    /// `xq`: B×Nq×d, `xkv`: B×Nk×d → B×Nq×d.
    pub fn forward(&self, xq: &Tensor, xkv: &Tensor, bias: Option<&Tensor>) -> candle_core::Result<Tensor> {
        let (b, nq, d) = xq.dims3()?;
        let q = self.split(&self.q.forward(xq)?)?;
        let k = self.split(&self.k.forward(xkv)?)?;
        let v = self.split(&self.v.forward(xkv)?)?;
        let scale = 1.0 / ((d / self.heads) as f64).sqrt();
        let mut logits = (q.matmul(&k.transpose(2, 3)?.contiguous()?)? * scale)?;
        if let Some(bias) = bias {
            logits = logits.broadcast_add(bias)?;
        }
        let att = candle_nn::ops::softmax(&logits, D::Minus1)?;
        let out = att.matmul(&v)?.transpose(1, 2)?.contiguous()?.reshape((b, nq, d))?;
        self.o.forward(&out)
    }
}

/// One pre-norm Transformer encoder layer.
#[derive(Debug, Clone)]
pub struct EncoderLayer {
    ln1: Ln,
    att: Attention,
    ln2: Ln,
    mlp: Mlp,
}

impl EncoderLayer {
    pub fn new(d: usize, heads: usize, hidden: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(EncoderLayer {
            ln1: Ln::new(d, vb.pp("ln1"))?,
            att: Attention::new(d, heads, vb.pp("att"))?,
            ln2: Ln::new(d, vb.pp("ln2"))?,
            mlp: Mlp::new(d, hidden, d, vb.pp("mlp"))?,
        })
    }
}

impl Module for EncoderLayer {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let h = self.ln1.forward(x)?;
        let x = (x + self.att.forward(&h, &h, None)?)?;
        &x + self.mlp.forward(&self.ln2.forward(&x)?)?
    }
}
