//! The shape of a 2-D convolution over one image.

/// The shape of a 2-D convolution over one image: input `channels × height × width`, a square
/// `kernel`, `stride` and zero `padding`; output positions `out_h × out_w`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Input channels.
    pub channels: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Kernel size (square).
    pub kernel: usize,
    /// Stride (both axes).
    pub stride: usize,
    /// Zero padding (both axes, both sides).
    pub padding: usize,
    /// Output height, `(height + 2·padding − kernel) / stride + 1`.
    pub out_h: usize,
    /// Output width.
    pub out_w: usize,
}

impl ConvGeometry {
    /// The geometry of a convolution, or an error when the kernel does not fit the padded input.
    pub fn new(
        channels: usize,
        (height, width): (usize, usize),
        kernel: usize,
        stride: usize,
        padding: usize,
    ) -> anyhow::Result<ConvGeometry> {
        anyhow::ensure!(
            kernel > 0 && stride > 0,
            "kernel and stride must be positive"
        );
        anyhow::ensure!(
            height + 2 * padding >= kernel && width + 2 * padding >= kernel,
            "kernel {kernel} larger than the padded input {height}x{width} (padding {padding})"
        );
        Ok(ConvGeometry {
            channels,
            height,
            width,
            kernel,
            stride,
            padding,
            out_h: (height + 2 * padding - kernel) / stride + 1,
            out_w: (width + 2 * padding - kernel) / stride + 1,
        })
    }

    /// Elements of one input image.
    pub fn input_len(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// Rows of the patch matrix: `channels · kernel²`.
    pub fn patch_len(&self) -> usize {
        self.channels * self.kernel * self.kernel
    }

    /// Columns of the patch matrix: output positions.
    pub fn positions(&self) -> usize {
        self.out_h * self.out_w
    }
}
